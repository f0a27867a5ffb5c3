#!/usr/bin/env bash
# Install ident the way a user does (a wheel built from the repository, into a fresh venv, no
# source tree on the path) and run the README's commands that need no other data on it.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
python="${PYTHON:-python3}"
work="$(mktemp -d)"
server=""
cleanup() { [ -n "$server" ] && kill "$server" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT

echo "== wheel: build"
"$python" -m venv "$work/build-venv"
PIP_CONSTRAINT="$repo/constraints.txt" "$work/build-venv/bin/pip" install --quiet --upgrade pip
PIP_CONSTRAINT="$repo/constraints.txt" "$work/build-venv/bin/pip" wheel --quiet --no-deps \
    -w "$work/dist" "$repo"
wheel="$(ls "$work"/dist/ident-*.whl)"
echo "built $(basename "$wheel") ($(du -k "$wheel" | cut -f1) kB)"

echo "== wheel: install into a fresh venv"
"$python" -m venv "$work/venv"
bin="$work/venv/bin"
PIP_CONSTRAINT="$repo/constraints.txt" "$bin/pip" install --quiet --upgrade pip
PIP_CONSTRAINT="$repo/constraints.txt" "$bin/pip" install --quiet "$wheel"

cd "$work"  # no source tree here: everything comes from the installed wheel
export IDENT_CACHE_DIR="$work/cache"
unset PYTHONPATH IDENT_DATASETS
"$bin/python" - <<'PY'
import ident, ident_service, ident.datasets, importlib.util
assert "site-packages" in ident.__file__ and "site-packages" in ident_service.__file__, ident.__file__
assert importlib.util.find_spec("service") is None, "a top-level package named service is installed"
PY
echo "== ident --version"; "$bin/ident" --version
echo "== ident robots"; "$bin/ident" robots --json > robots.json
"$bin/python" -c "import json; names = {r['name'] for r in json.load(open('robots.json'))}; \
assert {'planar3', 'panda', 'ur5', 'puma560', 'rpr'} <= names, names; print(sorted(names))"
echo "== ident examples"; "$bin/ident" examples examples --quiet && ls examples
echo "== ident baseparams --robot panda"; "$bin/ident" baseparams --robot panda > /dev/null
echo "== ident identify (first run after install)"
"$bin/ident" identify examples/planar3_excitation.mcap --robot planar3 \
    --validate examples/planar3_excitation.csv --true-params nominal \
    --out estimate.json --report report --quiet 2> identify.err
cat identify.err >&2
# nothing is compiled yet in this cache: the run says so before numba compiles
grep -q "^compiling kernels for first use (about [0-9]* s); ident compile does this once$" \
    identify.err || { echo "no first-compile notice from the first ident identify"; exit 1; }
"$bin/python" -c "import json; e = json.load(open('estimate.json')); \
assert len(e['values']) == 6, e['names']; print('beta =', [round(v, 4) for v in e['values']])"
ls report
echo "== the README's command-line section, on the examples"
mkdir readme && (cd readme && "$bin/ident" examples examples --quiet \
    && PATH="$bin:$PATH" "$bin/python" "$repo/.ci/readme_commands.py" "$repo/README.md")
echo "== ident serve"
port="$("$bin/python" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
"$bin/ident" serve --host 127.0.0.1 --port "$port" --data-dir "$work/data" > serve.log 2>&1 &
server=$!
"$bin/python" - "$port" <<'PY'
import json, sys, time, urllib.request
base = f"http://127.0.0.1:{sys.argv[1]}"
for _ in range(300):
    try:
        with urllib.request.urlopen(base + "/health", timeout=2) as r:
            assert r.status == 200
            break
    except OSError:
        time.sleep(0.2)
else:
    sys.exit(f"ident serve did not answer /health: {open('serve.log').read()}")
with urllib.request.urlopen(base + "/robots", timeout=10) as r:
    body = json.load(r)
items = body["items"] if isinstance(body, dict) and "items" in body else body
names = {item["name"] for item in items}
assert {"planar3", "panda"} <= names, names
print("/health 200; /robots:", sorted(names))
PY
echo "wheel smoke test passed"
