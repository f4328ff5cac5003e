"""The CPU code paths are pinned on import, before numpy loads, and a user's own choice wins."""

import os
import subprocess
import sys
from pathlib import Path

from maskdp_envs import kernels

SHOW = "import os; print(os.environ.get('ONEDNN_MAX_CPU_ISA'), os.environ.get('OPENBLAS_CORETYPE'))"


def test_pin_caps_onednn_and_on_avx512_openblas_and_aten_unless_the_environment_already_chose(monkeypatch):
    for variable in kernels.CAPS:
        monkeypatch.delenv(variable, raising=False)
    assert kernels.describe() == f"unpinned, on an {kernels.cpu_isa()} CPU"
    kernels.pin()
    assert os.environ[kernels.ISA_VARIABLE] == "AVX2"
    assert os.environ.get(kernels.OPENBLAS_VARIABLE) == ("Haswell" if kernels.cpu_isa() == "AVX512" else None)
    assert os.environ.get(kernels.ATEN_VARIABLE) == ("avx2" if kernels.cpu_isa() == "AVX512" else None)
    assert kernels.describe().startswith("ONEDNN_MAX_CPU_ISA=AVX2, ")
    monkeypatch.setenv(kernels.ISA_VARIABLE, "ALL")
    kernels.pin()
    assert os.environ[kernels.ISA_VARIABLE] == "ALL"


def _fresh(code: str, *args: str) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k not in kernels.CAPS}
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, check=True)
    return out.stdout.strip().splitlines()[-1].split()


def test_importing_the_package_pins_them_before_numpy_loads():
    expected = ["AVX2", "Haswell" if kernels.cpu_isa() == "AVX512" else "None"]
    # what the command line (maskdp_zoo.cli imports the package first) and the tests run with
    assert _fresh("import sys; import maskdp_zoo.cli; assert 'torch' not in sys.modules; " + SHOW) == expected
    assert _fresh("import maskdp_envs; " + SHOW) == expected


def test_torch_runs_the_pinned_aten_kernels():
    code = "import maskdp_zoo, torch; print(torch.backends.cpu.get_cpu_capability())"
    expected = "AVX2" if kernels.cpu_isa() in ("AVX512", "AVX2") else None
    if expected:
        assert _fresh(code) == [expected]


def test_the_training_benchmarks_run_pinned_too(tmp_path):
    # the scripts whose numbers the docs record (they import numpy before the package)
    code = (
        "import runpy, sys; root, script = sys.argv[1:]; "
        "sys.argv = ['offline_rl.py', '--report-only', '--tasks', 'walker-walk', '--methods', 'scratch', "
        "'--seeds', '0', '--results-root', root, '--out', root]; "
        "runpy.run_path(script, run_name='__main__'); " + SHOW
    )
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "offline_rl.py"
    assert _fresh(code, str(tmp_path), str(script))[0] == "AVX2"
