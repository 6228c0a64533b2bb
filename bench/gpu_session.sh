#!/bin/bash
# Runs on the GPU machine (../shared/tools/warp-gpu/README.md): install, CUDA tests, bench phases.
#   bench/gpu_session.sh install          # after the first call staged .gpu/warp.part.00 in $HOME/wstage
#   bench/gpu_session.sh tests            # the CUDA-selected tests, from a copy (the repo root would shadow the install)
#   bench/gpu_session.sh bench ARGS...    # thermoflex bench --device cuda:0 --json ARGS  -> $OUT/bench-<tag>.json
#   bench/gpu_session.sh cache            # the Warp kernel cache -> $OUT/kcache.tar.xz (carry it back as
#                                         # .gpu/kcache.tar.xz: install unpacks it, no first-use compilation)
# Python's output reaches the device tool only unbuffered: a call killed at its limit keeps what it printed.
set -e
export PYTHONPATH=$HOME/tfw:$HOME/site PATH=$HOME/tfw/bin:$PATH PYTHONUNBUFFERED=1
what=$1; shift
case $what in
  install)
    mkdir -p $HOME/site && cat $HOME/wstage/warp.part.00 .gpu/warp.part.01 | xz -d -T0 | tar -x -C $HOME/site
    if [ -d .gpu/dask ]; then python3 -m pip install -q --no-index --no-deps --target $HOME/site .gpu/dask/*.whl; fi
    # scikit-fem (pure Python) for the assembly ratio's reference, packed here by
    #   tar -cJf .gpu/skfem.tar.xz -C <site-packages> skfem scikit_fem-<version>.dist-info
    if [ -f .gpu/skfem.tar.xz ]; then tar -xJf .gpu/skfem.tar.xz -C $HOME/site; fi
    if [ -f .gpu/kcache.tar.xz ]; then mkdir -p ~/.cache/warp && tar -xJf .gpu/kcache.tar.xz -C ~/.cache/warp; fi
    python3 -m pip install -q --no-deps --no-build-isolation --no-index --upgrade --target $HOME/tfw .
    (cd /tmp && python3 -c "import warp, thermoflex_warp.kernels; warp.init(); print('warp', warp.__version__)") ;;
  tests)
    rm -rf /tmp/t2 && mkdir /tmp/t2 && cp -r tests examples /tmp/t2 && cd /tmp/t2
    python3 -m pytest -q -p no:cacheprovider tests -k cuda "$@" ;;
  cache)
    (cd ~/.cache/warp && tar -cJf ${OUT:-/tmp}/kcache.tar.xz .) ;;
  bench)
    tag=$1; shift
    mkdir -p /tmp/b && cd /tmp/b
    python3 -m thermoflex_warp bench --device cuda:0 --output ${OUT:-/tmp}/bench-$tag.json "$@" > /dev/null
    python3 -c "import json,sys; from thermoflex_warp.bench import print_table; print_table(json.load(open(sys.argv[1])))" ${OUT:-/tmp}/bench-$tag.json ;;
esac
