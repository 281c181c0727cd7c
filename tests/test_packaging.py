"""The distribution: what the wheel holds, the built wheel installed outside the checkout, and light imports.

The slow tests build the wheel once (``pip wheel``, with the ``[build-system]`` of
``pyproject.toml``), install it, not editable, into a fresh venv, and run every env id
and every ``vllsa`` subcommand's smallest case there from a folder outside the repo.
The venv borrows the dependencies already installed for this interpreter (a ``.pth``
file naming its site-packages), so nothing is downloaded but the build requirements.
"""

import importlib.metadata
import json
import os
import re
import select
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]


# -- light imports ------------------------------------------------------------------------------------------
def test_subpackages_import_under_the_namespace(tmp_path):
    import vllsa_gym.agents
    import vllsa_gym.baselines
    import vllsa_gym.bench
    import vllsa_gym.deploy
    import vllsa_gym.envs
    import vllsa_gym.viz

    assert vllsa_gym.envs.__file__.replace("\\", "/").endswith("envs/__init__.py")
    assert vllsa_gym.deploy.__name__ == "vllsa_gym.deploy"
    # only the vllsa_gym.* names exist (run away from the checkout, where ./envs is a folder)
    probe = subprocess.run([sys.executable, "-c", "import envs"], cwd=tmp_path, capture_output=True, text=True)
    assert "No module named 'envs'" in probe.stderr


@pytest.mark.slow
def test_core_imports_with_numpy_only():
    blocked = ["mujoco", "torch", "gymnasium", "stable_baselines3", "scipy", "matplotlib", "casadi", "can"]
    code = ("import sys\n"
            f"for m in {blocked!r}: sys.modules[m] = None\n"
            "import vllsa_gym, vllsa_gym.params, vllsa_gym.actuator, vllsa_gym.slider, vllsa_gym.joint_motor, "
            "vllsa_gym.kinematics, vllsa_gym.policy\n"
            "assert vllsa_gym.register_envs() == (), 'registered without gymnasium'\n")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.slow
def test_importing_vllsa_gym_registers_the_ids_without_mujoco():
    code = ("import sys, vllsa_gym, gymnasium\n"
            "print(sorted(i for i in gymnasium.registry if i.startswith('vllsa_gym/')))\n"
            "print('mujoco' in sys.modules, vllsa_gym.__version__, bool(vllsa_gym.__doc__))\n")
    ids, flags = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                check=True).stdout.splitlines()
    assert ids == str(sorted(["vllsa_gym/InPlaceHop-v0", "vllsa_gym/BoomHop-v0", "vllsa_gym/MonopodHop-v0"]))
    assert flags == f"False {importlib.metadata.version('vllsa-gym')} True"


def test_extras_table_matches_pyproject():
    from vllsa_gym.extras import EXTRA_OF_MODULE

    extras = PYPROJECT["project"]["optional-dependencies"]

    def name(requirement):
        return re.split(r"[\[=<>~!; ]", requirement, maxsplit=1)[0].lower()

    listed = {extra: {name(r) for r in reqs} for extra, reqs in extras.items()}
    for module, (distribution, extra) in EXTRA_OF_MODULE.items():
        assert distribution in listed[extra], (module, distribution, extra)
    # and the reverse: every third-party distribution of an extra (not the test tools) has its hint
    named = {d for d, _ in EXTRA_OF_MODULE.values()}
    for extra, names in listed.items():
        if extra != "test":
            assert names - {"vllsa-gym"} <= named, (extra, names - named)


# -- the wheel ------------------------------------------------------------------------------------------------
def _source_copy(target: Path) -> Path:
    """The checkout's files (git's tracked ones, else all but build outputs) copied to ``target``: setuptools
    builds in ``build/`` of the source tree, and a stale one there must neither feed the wheel nor be left behind."""
    if (REPO / ".git").exists():
        for path in _tracked_files("."):
            (target / path).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / path, target / path)
    else:
        shutil.copytree(REPO, target, dirs_exist_ok=True, ignore=shutil.ignore_patterns(
            ".venv", "build", "dist", "*.egg-info", "__pycache__", "out", "runs"))
    return target


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    source = _source_copy(tmp_path_factory.mktemp("source"))
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(source)],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stdout + build.stderr
    assert "would be ignored" not in build.stderr, build.stderr  # setuptools' warning of a folder left out
    return next(out.glob("vllsa_gym-*.whl"))


def _tracked_files(folder: str) -> list[str]:
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout: the tracked files are unknown")
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", folder], cwd=REPO,
                            capture_output=True, text=True, check=True)
    return listed.stdout.split()


@pytest.mark.slow
def test_wheel_holds_every_tracked_file_of_every_package_folder(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for package, folder in SETUPTOOLS["package-dir"].items():
        inside = package.replace(".", "/")
        for path in _tracked_files(folder):
            relative = path[len(folder):].lstrip("/")
            assert f"{inside}/{relative}" in names, f"{path} is not in the wheel as {inside}/{relative}"
    assert not any(n.startswith(("envs/", "deploy/", "agents/", "baselines/", "tests/")) for n in names)
    entry = [n for n in names if n.endswith("entry_points.txt")]
    assert entry and "vllsa = vllsa_gym.cli:main" in zipfile.ZipFile(wheel).read(entry[0]).decode()


def _site_dirs() -> list[str]:
    """This interpreter's site-packages folders (where the dependencies are installed)."""
    dirs = [p for p in sys.path if p.endswith(("site-packages", "dist-packages"))]
    return list(dict.fromkeys(dirs + [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]))


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory):
    """(venv python, venv bin folder, a working folder outside the repo) with the wheel installed."""
    root = tmp_path_factory.mktemp("fresh")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    # the venv's own site-packages comes first; the borrowed folders only add the dependencies
    (site / "borrowed_dependencies.pth").write_text("\n".join(_site_dirs()) + "\n")
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q",
                              str(wheel)], capture_output=True, text=True)
    assert install.returncode == 0, install.stdout + install.stderr
    work = root / "work"
    work.mkdir()
    where = subprocess.run([str(python), "-c", "import vllsa_gym; print(vllsa_gym.__file__)"], cwd=work,
                           capture_output=True, text=True, check=True).stdout.strip()
    assert Path(where).is_relative_to(site), f"vllsa_gym came from {where}, not from the installed wheel"
    return python, venv / "bin", work


def _env(bin_dir: Path) -> dict:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PATH": f"{bin_dir}:{os.environ['PATH']}"}
    env.pop("PYTHONPATH", None)
    return env


ENV_SMOKE = """
import gymnasium as gym, vllsa_gym
for env_id in vllsa_gym.ENV_IDS:
    env = gym.make(env_id)
    obs, info = env.reset(seed=0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs), env_id
    env.close()
for env_id in vllsa_gym.LEG_ENV_IDS:
    envs = gym.make_vec(env_id, num_envs=2)
    envs.reset(seed=0)
    envs.step(envs.action_space.sample())
    envs.close()
print("envs ok", vllsa_gym.__file__)
"""


@pytest.mark.slow
def test_installed_wheel_runs_every_env_id_outside_the_repo(installed):
    python, bin_dir, work = installed
    run = subprocess.run([str(python), "-c", ENV_SMOKE], cwd=work, capture_output=True, text=True, env=_env(bin_dir))
    assert run.returncode == 0, run.stdout + run.stderr
    assert "envs ok" in run.stdout and str(REPO) not in run.stdout


def _vllsa(bin_dir: Path, work: Path, *args, timeout=300):
    return subprocess.run([str(bin_dir / "vllsa"), *map(str, args)], cwd=work, capture_output=True, text=True,
                          env=_env(bin_dir), timeout=timeout)


TRAIN_TINY = ("train", "--env", "vllsa_gym/InPlaceHop-v0", "--algo", "ppo", "--timesteps", "64", "--n-envs", "1",
              "--eval-episodes", "1", "--name", "tiny", "--no-progress", "--env-kwarg", "max_time=0.8")
ZOO_AGENT = next((p.parent.name for p in sorted((REPO / "agents" / "zoo").glob("*/card.json"))
                  if json.loads(p.read_text())["env_id"] == "vllsa_gym/InPlaceHop-v0"), "cHS")
"""A shipped in-place agent for the bench case (cHS twice where the zoo has none)."""
SUBCOMMANDS = {
    # subcommand: (the extras' modules it needs, its smallest cases in order)
    "actuator": ((), [("actuator", "--no-plots")]),
    "calibrate": ((), [("calibrate", "--skip-slider")]),
    "bench": (("mujoco",), [("bench", "--env", "vllsa_gym/InPlaceHop-v0", "--policy", "cHS", "--policy",
                             ZOO_AGENT, "--episodes", "1", "--no-progress", "--out", "bench")]),
    "reproduce": (("mujoco",), [("reproduce", "--env", "vllsa_gym/InPlaceHop-v0", "--episodes", "1", "--no-progress",
                                 "--out", "repro", "--report", "repro/reproduction.md")]),
    "view": (("mujoco", "rerun"), [("view", "--policy", "VS", "--save", "view/vs.rrd")]),
    "train": (("stable_baselines3",), [TRAIN_TINY, ("export", "tiny", "--check-episodes", "1", "--onnx"),
                                       ("eval", "tiny", "--episodes", "1", "--no-progress")]),
    "optimal": (("casadi",), [("optimal", "point", "--k", "5", "--v", "0.6", "--N", "10")]),
}


@pytest.mark.slow
@pytest.mark.parametrize("subcommand", sorted(SUBCOMMANDS))
def test_installed_wheel_runs_each_subcommand_outside_the_repo(installed, subcommand):
    python, bin_dir, work = installed
    needs, cases = SUBCOMMANDS[subcommand]
    for module in needs:
        pytest.importorskip(module)
    folder = work / subcommand
    folder.mkdir()
    for case in cases:
        result = _vllsa(bin_dir, folder, *case)
        assert result.returncode == 0, f"vllsa {' '.join(case)}\n{result.stdout}\n{result.stderr}"
        assert "Traceback" not in result.stderr


@pytest.mark.slow
def test_installed_wheel_deploys_on_the_simulated_leg(installed, pty_pair, tmp_path):
    pytest.importorskip("mujoco")
    pytest.importorskip("can")
    python, bin_dir, work = installed
    a, b = pty_pair
    leg = subprocess.Popen([str(bin_dir / "vllsa"), "sim-leg", "--interface", "serial", "--channel", str(b),
                            "--clock", "lockstep"], cwd=work, env=_env(bin_dir), stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    try:
        # deploy once the leg serves (its first line): a leg that does not read yet would leave the
        # controller's start-up frames unsent, a send_failed fault, on a loaded machine
        ready, _, _ = select.select([leg.stdout], [], [], 120)
        assert ready and leg.stdout.readline().startswith("sim-leg on"), "the sim-leg did not start"
        # the controller on the project's buffered serial bus (python-can's stock one, through pyserial's
        # timed write, reports a timeout whenever the write call itself took longer than the 0.2 ms limit)
        deploy = _vllsa(bin_dir, work, "deploy", "--policy", "vs", "--interface", "vllsa_serial", "--channel", a,
                        "--clock", "lockstep", "--no-realtime", "--startup-timeout", "20",
                        "--log-dir", tmp_path / "run", timeout=180)
    finally:
        leg.terminate()
        leg.communicate(timeout=30)
    assert deploy.returncode == 0, deploy.stdout + deploy.stderr
    assert "outcome: completed" in deploy.stdout
    assert (tmp_path / "run" / "trace.csv").is_file()


@pytest.mark.slow
def test_installed_wheel_fits_a_deploy_log_outside_the_repo(installed, deploy_log):
    """``vllsa sysid`` of the wheel on a log that the repo's runtime writes (a log needs the runtime and the
    simulated leg on one in-process bus, so no command line of the wheel writes one)."""
    pytest.importorskip("mujoco.sysid")
    python, bin_dir, work = installed
    folder = work / "sysid"
    deploy_log(folder / "log", max_time=0.6)
    result = _vllsa(bin_dir, folder, "sysid", "log", "--out", "fit.json", "--params", "knee_motor.k_t",
                    "--no-progress")
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stdout + result.stderr
    assert "knee_motor.k_t" in json.loads((folder / "fit.json").read_text())["parameters"]


def test_no_console_script_is_left_out():
    """Every subcommand of ``vllsa`` is exercised by the installed-wheel tests above."""
    from vllsa_gym.cli import build_parser

    parser = build_parser()
    commands = set(parser._subparsers._group_actions[0].choices)
    covered = {case[0] for _, cases in SUBCOMMANDS.values() for case in cases} | {"deploy", "sim-leg", "sysid"}
    assert commands == covered, commands ^ covered


OUTSIDE = re.compile(r"\.\./shared|/work/|shared/(?:DESIGN|seeds)|\.\./\.\./")
"""What a path out of the checkout looks like: the developers' folders, or climbing above the repo root."""


def test_no_tracked_file_names_a_path_outside_the_repo():
    offenders = []
    for path in _tracked_files("."):
        file = REPO / path
        if file.suffix in {".png", ".zip", ".pkl", ".npz", ".onnx", ".rrd"} or not file.is_file():
            continue
        for number, line in enumerate(file.read_text(errors="replace").splitlines(), 1):
            if OUTSIDE.search(line) and "OUTSIDE = re.compile" not in line:
                offenders.append(f"{path}:{number}: {line.strip()[:100]}")
    assert not offenders, "\n".join(offenders)
