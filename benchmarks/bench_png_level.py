"""PNG encoding: time and size of every figure of a working directory at each zlib level.

    python benchmarks/bench_png_level.py --workdir DIR [--levels 1 2 3 4 5 6] [--repeat 3]

Draws every figure that has data once (Agg, dpi 100, as ``navlab-plot --save``), then encodes
the same pixels with PIL at each ``compress_level`` (what ``savefig(..., pil_kwargs=
{"compress_level": k})`` does after drawing) ``repeat`` times, and prints per level the total
encoding time (the median of the repeats), the total size of the files and their ratio to
level 6 (PIL's default).  The level ``navlab-plot`` uses is
``navlab.plot.parallel.PNG_COMPRESS_LEVEL`` (docs/figures.md "PNG files").
"""

from __future__ import annotations

import argparse
import io
import statistics
import time

import matplotlib
import numpy as np

matplotlib.use("Agg")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", required=True)
    ap.add_argument("--levels", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    from PIL import Image

    from navlab.plot import catalog
    from navlab.plot.data import load_plot_data
    from navlab.plot.menu import render
    data = load_plot_data(args.workdir)
    images = []
    for n in catalog.available_numbers(data):
        fig = render(catalog.get(n), data)
        fig.set_dpi(100)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())))
    print(f"{len(images)} figures of {args.workdir}")
    rows = {}
    for k in args.levels:
        times, size = [], 0
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            size = 0
            for im in images:
                buf = io.BytesIO()
                im.save(buf, format="png", compress_level=k)
                size += buf.tell()
            times.append(time.perf_counter() - t0)
        rows[k] = (statistics.median(times), size)
    ref = rows.get(6, next(iter(rows.values())))
    print("level  encode_s  size_MB  time/6  size/6")
    for k, (t, size) in rows.items():
        print(f"{k:5d}  {t:8.3f}  {size / 1e6:7.2f}  {t / ref[0]:6.2f}  {size / ref[1]:6.2f}")


if __name__ == "__main__":
    main()
