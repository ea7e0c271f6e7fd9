#!/bin/sh
# A rank count the case cannot use: mpirun must exit non-zero and say why, once.
#   refuse.sh OUTPUT_FILE MPIEXEC_COMMAND...
out=$1; shift
"$@" >"$out" 2>&1
rc=$?
cat "$out"
if [ "$rc" -eq 0 ]; then
  echo "refuse.sh: exit status 0, expected a refusal" >&2; exit 1
fi
n=$(grep -c "MPI ranks cannot be used here" "$out")
if [ "$n" -ne 1 ]; then
  echo "refuse.sh: expected the refusal message once, found it $n times" >&2; exit 1
fi
echo "refuse.sh: refused with exit status $rc"
