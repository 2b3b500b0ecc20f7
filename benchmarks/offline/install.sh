#!/usr/bin/env bash
# install.sh: on the offline GPU machine, from the project root: warp-lang from the three parts in
# /tmp/wk (../shared/docs/offline-gpu.md), the small wheels in /tmp/wk/extra, dask/ and pytest/ (where
# copied there), then the project itself; everything under /tmp/site and /tmp/proj:
#     bash benchmarks/offline/install.sh && export PYTHONPATH=/tmp/proj:/tmp/site
set -e
t0=$(date +%s)
# a wheel found in two folders (packaging is in dask/ and pytest/) makes pip refuse the whole
# install (session 7: "Cannot install packaging 26.4 and packaging 26.4"): each file name once
(cd /tmp/wk && cat warp.part0* > $(cat NAME) && python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site $(cat NAME) $(ls extra/*.whl dask/*.whl pytest/*.whl 2>/dev/null | awk -F/ '!seen[$NF]++'))
python3 -m pip install -q --no-deps --no-index --no-build-isolation --target /tmp/proj .
export PYTHONPATH=/tmp/proj:/tmp/site
python3 -c "import warp, distributed, splitcell; print('warp', warp.__version__, 'distributed', distributed.__version__)"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
echo "install $(( $(date +%s) - t0 )) s"
