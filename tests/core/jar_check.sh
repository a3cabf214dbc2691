#!/usr/bin/env bash
# The lcm-spy types jar holds every lane type and decodes what C++ encoded (JarCheck.java).
set -euo pipefail
build=${LANE_BUILD:?}
jar=$build/lcmtypes/lane_types.jar
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$build/bin/lane-lcm-samples" "$tmp"
cp=/usr/share/java/lcm.jar:$jar
javac -nowarn -cp "$cp" -d "$tmp" "$(dirname "$0")/JarCheck.java"
java -cp "$cp:$tmp" JarCheck "$jar" lcmtypes "$tmp"
