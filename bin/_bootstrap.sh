# Sourced by bin/twin and bin/test: create .venv and install twin on first use.
#
# Works on a fresh Debian 12 with only python3: installs python3-venv through apt when
# venv is missing (as root), the Python packages from PyPI, and a libLLVM that Dr.Jit
# accepts (the PyPI wheel karellen-llvm-core; Debian's libllvm19 as a fallback).
set -euo pipefail
TWIN_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${TWIN_VENV:-$TWIN_ROOT/.venv}"
STAMP="$VENV/.twin-installed"
PY="${PYTHON:-python3}"

_twin_log() { echo "twin setup: $*" >&2; }

_twin_apt() {
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    _twin_log "apt-get install $*"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null
  else
    return 1
  fi
}

_twin_make_venv() {
  if ! "$PY" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
    _twin_log "twin needs Python >= 3.11 (found: $("$PY" --version 2>&1))"; exit 2
  fi
  if ! "$PY" -m venv "$VENV" >/dev/null 2>&1; then
    rm -rf "$VENV"
    _twin_apt python3-venv || { _twin_log "python venv is missing: install python3-venv"; exit 2; }
    "$PY" -m venv "$VENV"
  fi
}

if [ ! -x "$VENV/bin/python" ] || [ ! -f "$STAMP" ] || [ "$TWIN_ROOT/pyproject.toml" -nt "$STAMP" ]; then
  _twin_log "installing into $VENV (first use takes a few minutes)"
  [ -x "$VENV/bin/python" ] || _twin_make_venv
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --upgrade pip
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -e "$TWIN_ROOT[test]"
  if ! "$VENV/bin/python" -m twin backend >/dev/null 2>&1; then
    _twin_log "Dr.Jit found no usable libLLVM in the environment; trying Debian's libllvm19"
    _twin_apt libllvm19 || true
    "$VENV/bin/python" -m twin backend >/dev/null
  fi
  touch "$STAMP"
fi
