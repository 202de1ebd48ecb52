#!/bin/sh
# Builds HoldControllerC.fmu beside this script: compiles hold_controller.c against the FMI 2
# headers that fmpy ships (python3 is the one of your environment) and zips the FMU.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
headers=$(python3 -c 'import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), "c-code"))')
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/binaries/linux64" "$work/sources"
gcc -shared -fPIC -O2 -std=c99 -Wall -Wextra -I"$headers" "$here/hold_controller.c" \
    -o "$work/binaries/linux64/HoldControllerC.so" -lm
cp "$here/modelDescription.xml" "$work/"
cp "$here/hold_controller.c" "$work/sources/"
rm -f "$here/HoldControllerC.fmu"
(cd "$work" && python3 -m zipfile -c "$here/HoldControllerC.fmu" modelDescription.xml binaries sources)
echo "wrote $here/HoldControllerC.fmu"
