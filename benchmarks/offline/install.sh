#!/usr/bin/env bash
# install.sh: on the offline GPU machine, from the project root: warp-lang from the three parts in
# /tmp/wk (../shared/docs/offline-gpu.md), the small wheels in /tmp/wk/extra, dask/ and pytest/ (where
# copied there), then the project itself; everything under /tmp/site and /tmp/proj:
#     bash benchmarks/offline/install.sh && export PYTHONPATH=/tmp/proj:/tmp/site
set -e
t0=$(date +%s)
(cd /tmp/wk && cat warp.part0* > $(cat NAME) && python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site $(cat NAME) extra/*.whl $(ls dask/*.whl pytest/*.whl 2>/dev/null))
python3 -m pip install -q --no-deps --no-index --no-build-isolation --target /tmp/proj .
export PYTHONPATH=/tmp/proj:/tmp/site
python3 -c "import warp, distributed, splitcell; print('warp', warp.__version__, 'distributed', distributed.__version__)"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
echo "install $(( $(date +%s) - t0 )) s"
