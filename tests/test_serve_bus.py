"""The virtual ORCA's Dynamixel bus (jacctl_serve): the codec against the protocol's
published packets, and round trips through dynamixel-sdk's and orca-core's own clients
over a real pseudo-terminal (fast: no physics, no camera)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

dxl = pytest.importorskip("dynamixel_sdk")

from jacctl_serve import protocol as P  # noqa: E402
from jacctl_serve.bus import Bus, Faults, PtyPort  # noqa: E402
from jacctl_serve.servo import Servo  # noqa: E402


def test_crc_and_packets_match_the_published_examples():
    # ROBOTIS e-manual, Protocol 2.0: ping ID 1, its status (model 1030, firmware 38),
    # and a read of Present Position (132, 4 bytes) of ID 1
    assert P.packet(1, P.PING) == bytes.fromhex("FFFFFD0001030001194E")
    assert P.status(1, 0, bytes.fromhex("060426")) == bytes.fromhex(
        "FFFFFD000107005500060426655D")
    assert P.packet(1, P.READ, bytes.fromhex("84000400")) == bytes.fromhex(
        "FFFFFD0001070002840004001D15")


def test_crc_agrees_with_the_sdk_and_stuffing_round_trips():
    sdk = dxl.PacketHandler(2.0)
    rng = np.random.default_rng(0)
    for n in (1, 7, 64, 300):
        data = bytes(rng.integers(0, 256, n, dtype=np.uint8))
        assert P.crc16(data) == sdk.updateCRC(0, list(data), n)
    params = bytes.fromhex("FFFFFD10FFFFFD")
    raw = P.packet(3, P.WRITE, params)
    assert raw.count(bytes.fromhex("FFFFFDFD")) == 2  # both occurrences stuffed
    parser = P.Parser()
    assert parser.feed(b"\x00\x13" + raw[:9]) == []  # garbage, then half a packet
    (pkt,) = parser.feed(raw[9:])
    assert (pkt.id, pkt.inst, pkt.params, pkt.crc_ok) == (3, P.WRITE, params, True)
    bad = raw[:-1] + bytes([raw[-1] ^ 1])
    (pkt,) = P.Parser().feed(bad)
    assert not pkt.crc_ok


PORTS: list = []  # the host port of the running test (for _retry)


@pytest.fixture
def bus():
    servos = [Servo(i) for i in (1, 2, 3)]
    b = Bus(servos, Faults())
    port = PtyPort(b, threading.Lock())
    port.start()
    ph = dxl.PortHandler(port.path)
    assert ph.openPort() and ph.setBaudRate(1_000_000)
    ph.ser.timeout = 0.002
    PORTS.append(ph)
    yield b, ph, dxl.PacketHandler(2.0)
    ph.closePort()
    port.close()


def _retry(fn, *args):
    """One bus transaction, retried on a timeout (a loaded test machine, not the bus)."""
    for _ in range(5):
        out = fn(*args)
        if dxl.COMM_RX_TIMEOUT not in (out if isinstance(out, tuple) else (out,)):
            return out
        time.sleep(0.05)  # a late answer would be read as the next one's: drop it
        PORTS[-1].ser.reset_input_buffer()
    return out


def _settle(done, timeout: float = 1.0) -> None:
    """Wait for an instruction that has no answer (sync / bulk write) to be read."""
    t = time.monotonic() + timeout
    while not done() and time.monotonic() < t:
        time.sleep(0.005)


def test_instructions_round_trip_through_the_sdk(bus):
    b, ph, pk = bus
    model, comm, err = _retry(pk.ping, ph, 2)
    assert (model, comm, err) == (1220, dxl.COMM_SUCCESS, 0)
    assert _retry(pk.write4ByteTxRx, ph, 2, 116, 123456) == (dxl.COMM_SUCCESS, 0)
    assert _retry(pk.read4ByteTxRx, ph, 2, 116) == (123456, dxl.COMM_SUCCESS, 0)
    # EEPROM (operating mode, 11) is locked while torque is on: the servo says so
    assert _retry(pk.write1ByteTxRx, ph, 2, 64, 1) == (dxl.COMM_SUCCESS, 0)
    assert _retry(pk.write1ByteTxRx, ph, 2, 11, 5) == (dxl.COMM_SUCCESS, P.ERR_ACCESS)
    assert _retry(pk.write1ByteTxRx, ph, 2, 132, 0)[1] == P.ERR_ACCESS  # read only
    w = dxl.GroupSyncWrite(ph, pk, 116, 4)
    for i in (1, 2, 3):
        w.addParam(i, list(P.u(-1000 * i, 4)))
    assert w.txPacket() == dxl.COMM_SUCCESS
    _settle(lambda: b.servos[3].get(116, 4) == -3000)
    for fast in (False, True):
        g = dxl.GroupSyncRead(ph, pk, 116, 4)
        for i in (1, 2, 3):
            g.addParam(i)
        assert _retry(g.fastSyncRead if fast else g.txRxPacket) == dxl.COMM_SUCCESS
        got = [P.s(P.u(g.getData(i, 116, 4), 4)) for i in (1, 2, 3)]
        assert got == [-1000, -2000, -3000]
    bw = dxl.GroupBulkWrite(ph, pk)
    bw.addParam(1, 102, 2, list(P.u(300, 2)))
    bw.addParam(3, 65, 1, [1])
    assert bw.txPacket() == dxl.COMM_SUCCESS
    _settle(lambda: b.servos[3].table[65] == 1)
    br = dxl.GroupBulkRead(ph, pk)
    br.addParam(1, 102, 2)
    br.addParam(3, 64, 2)
    assert _retry(br.txRxPacket) == dxl.COMM_SUCCESS
    assert br.getData(1, 102, 2) == 300 and br.getData(3, 65, 1) == 1
    pings, comm = pk.broadcastPing(ph)
    assert comm == dxl.COMM_SUCCESS and sorted(pings) == [1, 2, 3]
    # reg write waits for action; reboot clears RAM (torque off)
    assert _retry(pk.regWriteTxRx, ph, 1, 116, 4, list(P.u(77, 4))) == (dxl.COMM_SUCCESS, 0)
    assert b.servos[1].get(116, 4) == -1000
    assert _retry(pk.action, ph, 1) == dxl.COMM_SUCCESS
    _settle(lambda: b.servos[1].get(116, 4) == 77)
    assert b.servos[1].get(116, 4) == 77
    assert _retry(pk.reboot, ph, 2) == (dxl.COMM_SUCCESS, 0)
    assert b.insts[P.REBOOT] >= 1
    assert not b.servos[2].torque


def test_faults_reach_the_host_as_comm_errors(bus):
    b, ph, pk = bus
    b.faults.silent[2] = 0.0
    assert pk.ping(ph, 2)[1] == dxl.COMM_RX_TIMEOUT
    assert _retry(pk.ping, ph, 1)[1] == dxl.COMM_SUCCESS
    g = dxl.GroupSyncRead(ph, pk, 132, 4)
    for i in (1, 2, 3):
        g.addParam(i)
    assert g.fastSyncRead() != dxl.COMM_SUCCESS  # the chain's reply is never completed
    b.faults.silent.clear()
    b.faults.truncate = 1.0
    assert pk.read4ByteTxRx(ph, 1, 132)[1] in (dxl.COMM_RX_CORRUPT, dxl.COMM_RX_TIMEOUT)
    _settle(lambda: b.counts["truncated"] >= 1)
    assert b.counts["truncated"] >= 1


def test_orca_core_client_connects_reads_and_writes(bus):
    """orca-core's own Dynamixel client: connect (pings, error status, fast sync read probe),
    positions in and goals out, through the servos' control tables."""
    oc = pytest.importorskip("orca_core.hardware.dynamixel_client")
    b, ph, _ = bus
    ph.closePort()
    for s in b.servos.values():
        s.table[132:136] = P.u(2048 * s.id, 4)
    for _ in range(3):  # a ping lost to a loaded machine leaves a motor out: connect again
        client = oc.DynamixelClient([1, 2, 3], ph.port_name, 1_000_000)
        client.connect()
        if client.responding_motor_ids() == [1, 2, 3]:
            break
        type(client).OPEN_CLIENTS.discard(client)
        client.port_handler.closePort()
    try:
        assert client.responding_motor_ids() == [1, 2, 3]
        client.port_handler.ser.timeout = 0.002
        pos = client.read_position_velocity_current().position
        assert np.allclose(pos, [np.pi * i for i in (1, 2, 3)], atol=1e-6)
        client.set_torque_enabled([1, 2, 3], True)
        client.write_desired_pos([1, 2, 3], np.array([0.5, -0.25, 1.0]))
        for _ in range(100):  # a sync write has no answer: the bus may not have read it yet
            goals = [b.servos[i].get(116, 4) * 2 * np.pi / 4096 for i in (1, 2, 3)]
            if np.allclose(goals, [0.5, -0.25, 1.0], atol=2 * np.pi / 4096):
                break
            time.sleep(0.01)
        assert np.allclose(goals, [0.5, -0.25, 1.0], atol=2 * np.pi / 4096)
        assert all(b.servos[i].torque for i in (1, 2, 3))
    finally:
        type(client).OPEN_CLIENTS.discard(client)
        client.port_handler.closePort()


def test_motor_positions_read_back_as_joint_angles_through_orca_core(tmp_path):
    """The plant's motors and the files it writes: orca-core's own motor -> joint map with
    the written config.yaml and calibration.yaml gives the simulator's joint angles back
    (hardware degrees), inverted motors and tendon ratios included."""
    pytest.importorskip("orca_core")
    from orca_core import load_hand

    from jacctl import PluginManager
    from jacctl_serve.files import bundled_config, write_hand_files
    from jacctl_serve.plant import POS_SCALE, Plant

    plugin = PluginManager().get("hand", "orca-sim")
    hand = plugin.factory(plugin.factory.Config(markers=False))
    hand.open(np.random.default_rng(0))
    core, _ = bundled_config()
    plant = Plant(hand, core, seed=3)
    write_hand_files(tmp_path, plant, "/dev/null", core)
    orca = load_hand(config_path=str(tmp_path / "config.yaml"),
                     calibration_path=str(tmp_path / "calibration.yaml"),
                     engage_feedback=False, engage_sensors=False)
    assert orca.calibrated
    orca._wrap_offsets_dict = {i: 0.0 for i in orca.config.motor_ids}  # not connected
    ticks = []
    for mid in orca.config.motor_ids:  # what a position read of each servo returns
        s = next(s for s in plant.servos if s.id == mid)
        err, data = s.read(132, 4)
        ticks.append(P.s(data) * POS_SCALE)
    got = orca._motor_to_joint_pos(np.array(ticks))
    want = plant.joint_deg()
    assert {j for j, mo in plant.motors.items() if mo.inverted}  # some motors are inverted
    for joint, deg in want.items():
        assert got[joint] == pytest.approx(deg, abs=0.1), joint  # 1 tick ~ 0.05-0.1 deg
