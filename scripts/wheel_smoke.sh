#!/usr/bin/env bash
# Build the wheel, install it into a brand-new venv with the pinned stack, and use the bundled
# zoo offline from a directory outside the repository, as a user of a regular install would.
#   bash scripts/wheel_smoke.sh            (prints the wheel's size; exits non-zero on any failure)
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
python -m venv "$work/venv"
py="$work/venv/bin/python"
"$py" -m pip install --quiet torch==2.13.0
"$py" -m pip wheel --quiet --no-deps "$repo" -w "$work/dist"
wheel="$(ls "$work"/dist/maskdp_zoo-*.whl)"
"$py" -m pip install --quiet -c "$repo/constraints.txt" "$wheel"
echo "wheel: $(basename "$wheel"), $(du -k "$wheel" | cut -f1) KiB ($(python -c "import os,sys; print(f'{os.path.getsize(sys.argv[1]) / 2**20:.1f}')" "$wheel") MiB)"
cd "$work"
export HF_HUB_OFFLINE=1 MUJOCO_GL=egl
"$py" - <<'PY'
import importlib.util
import gymnasium as gym
import maskdp_zoo
from maskdp_zoo import MaskDP

assert importlib.util.find_spec("envs") is None, "a bare top-level `envs` module is installed"
assert "site-packages" in maskdp_zoo.__file__, maskdp_zoo.__file__
policy = MaskDP.from_pretrained("maskdp-walker")
expert = maskdp_zoo.from_pretrained("td3-walker-walk")
env = gym.make("maskdp/walker-walk-goal-v0")
obs, info = env.reset(seed=0)
policy.reset()
obs, reward, terminated, truncated, info = env.step(policy.act(obs))
print("wheel smoke: from_pretrained, gym.make and one step work outside the repo; first reward", reward)
PY
"$work/venv/bin/maskdp-zoo" list
# The main job's worker processes, from the regular install (one domain and kind, to stay short).
"$work/venv/bin/maskdp-zoo" benchmark --small --domain cheetah --kind goal --jobs 2 --no-plots --out "$work/bench" > "$work/bench.log"
if ! grep -q "cheetah-run goal MaskDP (closed)" "$work/bench.log"; then
    echo "wheel smoke: benchmark --jobs 2 printed no MaskDP result:"; cat "$work/bench.log"; exit 1
fi
echo "wheel smoke: benchmark --jobs 2 runs its worker processes from the wheel"
