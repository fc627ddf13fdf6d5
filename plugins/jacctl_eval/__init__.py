"""jacctl_eval: the paper's evaluation as commands, ``jacctl ablate`` and ``jacctl report``.

Registered through the ``jacctl`` entry-point group (``eval = "jacctl_eval"``); the
commands arrive through the ``jacctl_commands`` hook like any plugin's. See
docs/evaluation.md.

* :mod:`jacctl_eval.conditions`: the ablation conditions as ``--set`` overrides;
* :mod:`jacctl_eval.sweep`: jobs, the worker, the local-process and Ray backends;
* :mod:`jacctl_eval.table`: outcome classification and the ablation table;
* :mod:`jacctl_eval.report`: windows, trend, conditioning and figures of run folders;
* :mod:`jacctl_eval.commands`: the click commands.
"""

from jacctl import hookimpl


@hookimpl
def jacctl_commands():
    from .commands import ablate, report

    return [ablate, report]
