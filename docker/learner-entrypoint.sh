#!/bin/sh
# Entrypoint of the learner service in docker/compose.yaml. Its arguments are a `tether learn`
# command that names a run directory with `--run-dir DIR`. The learner works on the first of
# DIR, DIR-2, DIR-3, ... that holds no finished run (a finished run has summary.json):
#   - a directory that holds a run (the container restarted after the learner crashed or was
#     killed, or `up` again after an interrupted run): `tether learn --resume` continues it
#     exactly, from its last resume point, with the run's own config;
#   - a new directory: the command as given starts the run there.
# So every `up` after a finished run starts a fresh one, and a crash costs only what came
# after the last resume point. See docs/docker.md.
set -eu

base=
prev=
for arg in "$@"; do
    if [ "$prev" = --run-dir ]; then base=$arg; fi
    prev=$arg
done
if [ -z "$base" ]; then
    echo "learner-entrypoint: the command must name its run directory with --run-dir" >&2
    exit 2
fi

dir=$base
n=1
while [ -e "$dir/summary.json" ]; do
    n=$((n + 1))
    dir=$base-$n
done

if [ -e "$dir/config.yaml" ]; then
    echo "learner-entrypoint: $dir holds an unfinished run; continuing it" >&2
    exec tether learn --resume "$dir"
fi

# A fresh run: the command as given, with the run directory chosen above.
prev=
for arg in "$@"; do
    shift
    if [ "$prev" = --run-dir ]; then arg=$dir; fi
    set -- "$@" "$arg"
    prev=$arg
done
exec tether "$@"
