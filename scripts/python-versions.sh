# Sourced by scripts/bootstrap and scripts/test-interpreters: the supported interpreters and how to ask one.
# The pinned ROS 2 Jazzy wheels exist for CPython 3.11, 3.12 and 3.13 (newest first).
SUPPORTED=(3.13 3.12 3.11)
# "X.Y EXECUTABLE" of an interpreter (a pyenv shim answers with the real executable), or nothing.
py_info() { "$1" -c 'import sys; print("%d.%d" % sys.version_info[:2], sys.executable)' 2>/dev/null || true; }
supported() { local v; for v in "${SUPPORTED[@]}"; do [[ "$1" == "$v" ]] && return 0; done; return 1; }
# The executable of Python $1 on PATH (python$1, or python3 when it is that version); with "pyenv" as $2 also a
# pyenv installation of it. Nothing (status 1) when there is none.
find_python() {
  local v="$1" cv exe cand root
  for cand in "python$v" python3; do
    command -v "$cand" >/dev/null 2>&1 || continue
    read -r cv exe <<< "$(py_info "$cand")"
    [[ "$cv" == "$v" ]] && { echo "$exe"; return 0; }
  done
  if [[ "${2:-}" == pyenv ]] && command -v pyenv >/dev/null 2>&1; then
    root="$(pyenv root)"
    for cand in "$root"/versions/"$v".*/bin/python"$v"; do
      [[ -x "$cand" ]] || continue
      read -r cv exe <<< "$(py_info "$cand")"
      [[ "$cv" == "$v" ]] && { echo "$exe"; return 0; }
    done
  fi
  return 1
}
