# The pixels where two pictures of one view differ (with and without the colliders), for the
# viewer's screenshots and taut render's pictures of the same frame (tests/viewer/test_view.sh):
# a pixel differs where its R + G + B changes by more than 30 (of 765). Prints
# "FRACTION_VIEW FRACTION_RENDER IOU" over the columns x >= X0 (right of the viewer's panel).
#   python3 diff_masks.py VIEW_WITH VIEW_WITHOUT RENDER_WITH RENDER_WITHOUT X0 PNG_STATS_DIR
import sys
sys.path.insert(0, sys.argv[6])
from png_stats import read_png

def diff(path_a, path_b, x0):
    wa, ha, ra = read_png(path_a)
    wb, hb, rb = read_png(path_b)
    assert (wa, ha) == (wb, hb), "pictures of different sizes"
    m = set()
    for y in range(ha):
        a, b = ra[y], rb[y]
        for x in range(x0, wa):
            i = 3 * x
            if abs(a[i] + a[i + 1] + a[i + 2] - b[i] - b[i + 1] - b[i + 2]) > 30:
                m.add((x, y))
    return m, (wa - x0) * ha

x0 = int(sys.argv[5])
v, nv = diff(sys.argv[1], sys.argv[2], x0)
r, nr = diff(sys.argv[3], sys.argv[4], x0)
union = len(v | r)
print("%.4f %.4f %.4f" % (len(v) / nv, len(r) / nr, (len(v & r) / union) if union else 0.0))
