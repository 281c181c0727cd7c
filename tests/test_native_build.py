"""The C tick kernel built with the package: in the wheel, loaded without a compiler, checked, and missed.

The kernel (``envs/native/leg_ticks.c``) is compiled by ``setup.py`` when the
package is built and loaded by ``vllsa_gym.envs.native_library``; where it is
absent the envs warn once and tick in Python.
"""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import venv
import warnings
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.envs import native_library, native_tick
from vllsa_gym.envs.vector_env import LegHopVectorEnv

REPO = Path(__file__).resolve().parents[1]
INPLACE = "vllsa_gym/InPlaceHop-v0"
QUICK = dict(max_time=1.2, settle_time=0.05)
_NOT_SOURCES = (".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis",
                "runs", "out", "_leg_ticks*")  # what the wheel build's copy of the checkout leaves out
COMPILERS = ("cc", "gcc", "clang", "cl", "c99")


def test_the_committed_layout_header_is_the_layout():
    header = native_library.SOURCE.parent / "layout.h"
    assert header.read_text() == native_tick.layout_header(), (
        "envs/native/layout.h is stale; rewrite it: python -c \"from vllsa_gym.envs.native_tick import "
        "layout_header; open('envs/native/layout.h', 'w').write(layout_header())\"")


def test_the_build_pins_the_mujoco_the_sim_extra_pins():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())
    build = [r for r in project["build-system"]["requires"] if r.startswith("mujoco")]
    runtime = [r for r in project["project"]["optional-dependencies"]["sim"] if r.startswith("mujoco")]
    assert build == runtime and build[0].startswith("mujoco==")  # the kernel reads mjData's fields


def test_this_install_runs_the_compiled_kernel():
    path = native_library.kernel_path()
    assert path is not None and path.name.startswith("_leg_ticks")
    env = gym.make(INPLACE, **QUICK).unwrapped
    assert env.engine == "c"
    assert gym.make(INPLACE, native_tick=False, **QUICK).unwrapped.engine == "python"


def test_a_kernel_built_from_other_sources_is_refused(tmp_path, monkeypatch):
    edited = tmp_path / "leg_ticks.c"
    edited.write_text(native_library.SOURCE.read_text() + "\n/* an edit after the build */\n")
    monkeypatch.setattr(native_library, "SOURCE", edited)
    with pytest.raises(RuntimeError, match="built from other sources than leg_ticks.c.*pip install"):
        native_library.open_library(native_library.kernel_path())


def _rollout(env, seed: int, steps: int) -> list:
    rng = np.random.default_rng(seed)
    log = [repr(env.reset(seed=seed))]
    for _ in range(steps):
        log.append(repr(env.step(env.action_space.sample() if rng.random() < 0.5 else 1)))
    return log


def test_without_a_kernel_the_env_warns_once_at_the_users_line_and_ticks_as_python(monkeypatch):
    monkeypatch.setattr(native_library, "kernel_path", lambda: None)  # a package built without a compiler
    monkeypatch.setattr(native_library, "_KERNEL", [])
    monkeypatch.setattr(native_library, "_warned", set())
    with pytest.warns(RuntimeWarning, match="native tick is unavailable.*no compiled kernel") as caught:
        env = gym.make(INPLACE, **QUICK)
    assert len(caught) == 1 and caught[0].filename == __file__  # it names this line, not the package's
    assert env.unwrapped.engine == "python"
    with warnings.catch_warnings(record=True) as again:
        warnings.simplefilter("always")
        gym.make(INPLACE, **QUICK)  # once per process
    assert not [w for w in again if "native tick" in str(w.message)]
    env.action_space.seed(3)
    reference = gym.make(INPLACE, native_tick=False, **QUICK)
    reference.action_space.seed(3)
    assert _rollout(env, 3, 40) == _rollout(reference, 3, 40)
    with pytest.raises(RuntimeError, match="no compiled kernel"):
        gym.make(INPLACE, native_tick=True)


def test_the_vector_envs_rows_on_threads_equal_them_on_one():
    # 13 rows on 3 threads: chunks of 2 rows and a last of 1, taken by whichever thread is free
    runs = []
    for nthread in (1, 3):
        envs = gym.make_vec(INPLACE, num_envs=13, nthread=nthread, **QUICK)
        rng = np.random.default_rng(5)
        log = [envs.reset(seed=5)[0].tobytes()]
        for _ in range(70):  # past the 60-step time limit: autoresets run in the batch call too
            obs, reward, terminated, truncated, info = envs.step(rng.integers(0, 2, 13))
            log += [obs.tobytes(), reward.tobytes(), terminated.tobytes(), truncated.tobytes(), repr(info["events"])]
        runs.append(log)
    assert isinstance(envs.unwrapped, LegHopVectorEnv) and runs[0] == runs[1]


def _site_dirs() -> list[str]:
    """This interpreter's folders of installed distributions (the fresh venv borrows them)."""
    dirs = {sysconfig.get_path("purelib"), sysconfig.get_path("platlib")}
    dirs |= {p for p in sys.path if Path(p).name in ("site-packages", "dist-packages")}
    return sorted(d for d in dirs if Path(d).is_dir())


def _timer_callback():
    import ctypes

    return ctypes.c_void_p.in_dll(ctypes.CDLL(str(native_library.mujoco_library_path())), "mjcb_time")


def test_the_kernel_steps_without_mujocos_stage_timers_and_puts_them_back():
    """The mujoco module's default ``mjcb_time`` reads the clock at every stage of every mj_step; the kernel's
    steps run without it (the env's mjData.timer stays zero), and the callback is back after each call."""
    import mujoco

    callback = _timer_callback()
    default = callback.value
    assert default is not None  # installed by the mujoco module at import
    env = gym.make(INPLACE, **QUICK)
    env.reset(seed=0)
    env.step(1)
    data = env.unwrapped.plant.data
    assert data.timer[mujoco.mjtTimer.mjTIMER_STEP].number > 0  # the kernel did step it
    assert data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration == 0.0
    assert callback.value == default
    venv = gym.make_vec(INPLACE, num_envs=3, **QUICK)
    venv.reset(seed=0)
    venv.step(np.ones(3, dtype=int))
    assert callback.value == default
    venv.close()
    other = mujoco.MjData(env.unwrapped.plant.model)  # MuJoCo outside the kernel keeps its timers
    mujoco.mj_step(env.unwrapped.plant.model, other)
    assert other.timer[mujoco.mjtTimer.mjTIMER_STEP].duration > 0.0


def test_the_timer_pause_restores_the_callback_after_overlapping_calls_on_threads():
    import threading

    native_library.load_kernel()
    callback = _timer_callback()
    default = callback.value
    inside, release = threading.Barrier(3, timeout=30), threading.Event()

    def call():
        with native_library.stage_timers_paused():
            inside.wait()
            release.wait(30)

    threads = [threading.Thread(target=call) for _ in range(2)]
    for t in threads:
        t.start()
    inside.wait()
    assert callback.value is None  # both in flight
    release.set()
    for t in threads:
        t.join()
    assert callback.value == default


def test_a_wheel_carries_the_kernel_and_runs_it_without_a_compiler(tmp_path):
    source = tmp_path / "src"  # a copy of the checkout: the build writes nothing into the repo
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(*_NOT_SOURCES))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path / "dist"), "."],
                   cwd=source, check=True, capture_output=True)
    wheel = next((tmp_path / "dist").glob("vllsa_gym-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert [n for n in names if n.startswith("vllsa_gym/envs/_leg_ticks.")], names  # the compiled kernel
    assert {"vllsa_gym/envs/native/leg_ticks.c", "vllsa_gym/envs/native/layout.h"} <= set(names)

    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=False)
    scripts = env_dir / ("Scripts" if os.name == "nt" else "bin")
    python = scripts / ("python.exe" if os.name == "nt" else "python")
    site = Path(subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               check=True, capture_output=True, text=True).stdout.strip())
    # the dependencies from this interpreter's folders: plain path lines, so their .pth files (an editable
    # vllsa_gym's finder among them) are not run, and the venv's own site-packages comes first
    (site / "borrowed_dependencies.pth").write_text("\n".join(_site_dirs()) + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q", str(wheel)],
                   check=True, capture_output=True)
    home, work = tmp_path / "home", tmp_path / "work"
    home.mkdir()
    work.mkdir()
    path = str(scripts)
    assert not any(shutil.which(cc, path=path) for cc in COMPILERS)
    environ = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CC", "VIRTUAL_ENV")}
    environ.update(PATH=path, HOME=str(home), USERPROFILE=str(home), XDG_CACHE_HOME=str(home / ".cache"))
    code = ("import json, warnings\n"
            "warnings.simplefilter('error', RuntimeWarning)\n"
            "import gymnasium as gym, vllsa_gym, vllsa_gym.envs\n"
            "from vllsa_gym.envs import native_library\n"
            f"env = gym.make({INPLACE!r}, max_time=0.5)\n"
            "env.reset(seed=0)\n"
            "steps = len([env.step(1) for _ in range(20)])\n"
            "print(json.dumps(dict(engine=env.unwrapped.engine, package=vllsa_gym.__file__, steps=steps,\n"
            "                      kernel=str(native_library.kernel_path()))))\n")
    run = subprocess.run([python, "-c", code], cwd=work, env=environ, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout.splitlines()[-1])
    assert result["engine"] == "c" and result["steps"] == 20
    assert Path(result["package"]).is_relative_to(env_dir) and Path(result["kernel"]).is_relative_to(env_dir)
    assert not any(home.iterdir()), list(home.rglob("*"))  # nothing compiled or cached into the home folder
