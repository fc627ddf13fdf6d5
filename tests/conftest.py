import atexit
import os
import shutil
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
# One cache folder for the whole session (jacctl.cache), inherited by the runs the tests start
# as subprocesses: a scene's camera view is searched once per session, not once per build,
# and nothing is read from or left in the user's own cache.
if "JACCTL_CACHE_DIR" not in os.environ:
    os.environ["JACCTL_CACHE_DIR"] = tempfile.mkdtemp(prefix="jacctl-test-cache-")
    atexit.register(shutil.rmtree, os.environ["JACCTL_CACHE_DIR"], True)
