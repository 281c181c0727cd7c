"""Fixtures shared by the test modules, and skipping what needs an extra that is not installed.

A test module whose import fails for an optional dependency of vllsa-gym (one that
:data:`vllsa_gym.extras.EXTRA_OF_MODULE` names: mujoco for ``[sim]``, torch for
``[train]``, ...) is skipped with the ``pip install "vllsa-gym[EXTRA]"`` that
provides it, and so is a test whose set-up or body stops on such an import or on
the suite's own message naming that install. Any other import error still fails. With ``[all,test]`` installed, as
``scripts/test.sh`` does, nothing is skipped for this.
"""

import math
import re
import shutil
import subprocess
import time

import pytest

from vllsa_gym.extras import missing_extra_message


_SUITE_HINT = re.compile(r"""pip install ["']vllsa-gym\[\w+\]""")
"""The install hint the suite's own messages end in (an ImportError of ``rerun_log``, a ``vllsa`` exit)."""


def _skip_for_missing_extra(err: BaseException, what: str) -> None:
    """``pytest.skip`` when ``err`` is the import of an optional dependency, or the suite's own message
    saying that one is missing; return otherwise."""
    if isinstance(err, ModuleNotFoundError):
        hint = missing_extra_message(err)
        if hint is not None:
            pytest.skip(f"{what} {hint}", allow_module_level=True)
    if isinstance(err, (ImportError, SystemExit)) and _SUITE_HINT.search(str(err)):
        pytest.skip(f"{what}: {err}", allow_module_level=True)


class _ModuleNeedingExtras(pytest.Module):
    def _getobj(self):
        try:
            return super()._getobj()
        except pytest.Collector.CollectError as err:
            _skip_for_missing_extra(err.__cause__, self.path.name)
            raise


def pytest_pycollect_makemodule(module_path, parent):
    """Test modules whose import may stop on a missing extra (they are then skipped, naming it)."""
    return _ModuleNeedingExtras.from_parent(parent, path=module_path)


def _skipping_missing_extras(what: str):
    """The body of a wrapper hook: the wrapped step, skipped (naming ``what``) when it stops on a missing extra."""
    try:
        return (yield)
    except (ImportError, SystemExit) as err:
        _skip_for_missing_extra(err, what)
        raise


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    return (yield from _skipping_missing_extras("its fixture"))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    return (yield from _skipping_missing_extras("the test"))


@pytest.fixture
def pty_pair(tmp_path):
    """Two linked ptys from socat, for python-can's serial interfaces in two processes (paths A, B)."""
    if shutil.which("socat") is None:
        pytest.skip("socat is not installed (apt-get install socat)")
    try:
        import serial  # noqa: F401
    except ImportError:
        pytest.skip("python-can's serial interface needs pyserial (pip install pyserial)")
    a, b = tmp_path / "ptyA", tmp_path / "ptyB"
    proc = subprocess.Popen(["socat", f"pty,raw,echo=0,link={a}", f"pty,raw,echo=0,link={b}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(200):
        if a.exists() and b.exists():
            break
        time.sleep(0.02)
    yield a, b
    proc.terminate()
    proc.wait(timeout=10)


MAX_HOPS = 8
"""Hops after which a logged run ends (its ``max_time`` ends it first)."""


def _deploy_log(folder, plant_params=None, max_time=3.0, faults=()):
    """A vllsa deploy run of the VS policy (a hop each 2 s of ``max_time``) on the simulated leg: frames.asc
    and trace.csv in ``folder``."""
    from vllsa_gym.deploy.policies import load_policy
    from vllsa_gym.deploy.runtime import RuntimeConfig
    from vllsa_gym.deploy.safety import SafetyLimits
    from vllsa_gym.deploy.sim_run import run_on_sim_leg

    config = RuntimeConfig(n_hops=MAX_HOPS, max_time=max_time, listen_time=0.0, session_id=7,
                           limits=SafetyLimits(angle_margin=math.radians(5.0)))
    run_on_sim_leg(load_policy("vs"), config, folder, plant_params, faults)
    return folder


@pytest.fixture(scope="session")
def deploy_log():
    """:func:`_deploy_log`: writes a vllsa deploy log folder of the VS policy on the simulated leg."""
    return _deploy_log
