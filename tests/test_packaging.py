"""The distribution: package-dir mapping in a wheel, light imports of core and deploy."""

import subprocess
import sys
import zipfile

REPO = __import__("pathlib").Path(__file__).resolve().parents[1]


def test_subpackages_import_under_the_namespace(tmp_path):
    import vllsa_gym.agents
    import vllsa_gym.baselines
    import vllsa_gym.deploy
    import vllsa_gym.envs

    assert vllsa_gym.envs.__file__.replace("\\", "/").endswith("envs/__init__.py")
    assert vllsa_gym.deploy.__name__ == "vllsa_gym.deploy"
    # only the vllsa_gym.* names exist (run away from the checkout, where ./envs is a folder)
    probe = subprocess.run([sys.executable, "-c", "import envs"], cwd=tmp_path, capture_output=True, text=True)
    assert "No module named 'envs'" in probe.stderr


def test_core_imports_with_numpy_only():
    blocked = ["mujoco", "torch", "gymnasium", "stable_baselines3", "scipy", "matplotlib", "casadi", "can"]
    code = ("import sys\n"
            f"for m in {blocked!r}: sys.modules[m] = None\n"
            "import vllsa_gym.params, vllsa_gym.actuator, vllsa_gym.slider, vllsa_gym.joint_motor, "
            "vllsa_gym.kinematics, vllsa_gym.policy\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_wheel_maps_the_top_level_folders(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                    "-w", str(tmp_path), str(REPO)], check=True, capture_output=True)
    wheel = next(tmp_path.glob("vllsa_gym-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for module in ("vllsa_gym/__init__.py", "vllsa_gym/actuator.py", "vllsa_gym/envs/__init__.py",
                   "vllsa_gym/baselines/__init__.py", "vllsa_gym/agents/__init__.py", "vllsa_gym/deploy/__init__.py",
                   "vllsa_gym/envs/native/leg_ticks.c"):  # the single env's C tick, compiled on first use
        assert module in names
    assert not any(n.startswith(("envs/", "deploy/", "tests/")) for n in names)
    entry = [n for n in names if n.endswith("entry_points.txt")]
    assert entry and "vllsa = vllsa_gym.cli:main" in zipfile.ZipFile(wheel).read(entry[0]).decode()
