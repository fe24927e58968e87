# Compares the objects in two pictures of one frame (tests/viewer/test_view.sh): the viewer's
# screenshot and taut render's picture at the same camera. An object pixel is one of object 0's
# colour (orange, taut::object_color(0) = (0.85, 0.33, 0.10)): red well above green and blue,
# which no sky, ground, shadow or panel pixel is. Prints "OBJECT_FRACTION_A OBJECT_FRACTION_B
# IOU STDDEV_A" over the columns x >= X0 (right of the panel).
import sys
sys.path.insert(0, sys.argv[4])
from png_stats import read_png

def mask(path, x0):
    w, h, rows = read_png(path)
    m = set()
    vals = []
    for y in range(h):
        r = rows[y]
        for x in range(x0, w):
            R, G, B = r[3 * x], r[3 * x + 1], r[3 * x + 2]
            vals.append(R + G + B)
            if R > G + 40 and R > B + 70:
                m.add((x, y))
    mean = sum(vals) / len(vals)
    sd = (sum((v - mean) ** 2 for v in vals) / len(vals)) ** 0.5 / 3
    return m, (w - x0) * h, sd

x0 = int(sys.argv[3])
a, na, sd = mask(sys.argv[1], x0)
b, nb, _ = mask(sys.argv[2], x0)
union = len(a | b)
print("%.4f %.4f %.4f %.2f" % (len(a) / na, len(b) / nb, (len(a & b) / union) if union else 0.0, sd))
