"""Checks a screenshot of tether's default blueprint: the hull's yellow (240, 200, 40, any shade)
must cover a plausible share of the 3D view (the left panel), i.e. the vehicle is in view and the camera is
neither inside the hull nor far away. Saves a README-sized copy to the second argument."""

import sys

import numpy as np
from PIL import Image

# The 3D view's share of the window in the default blueprint (left of the tabs, above the time
# panel), as fractions of width and height.
PANEL = (0.13, 0.06, 0.46, 0.71)
LOW, HIGH = 0.001, 0.10


def main() -> int:
    shot, out = sys.argv[1], sys.argv[2]
    img = Image.open(shot).convert("RGB")
    w, h = img.size
    box = tuple(int(f * s) for f, s in zip(PANEL, (w, h, w, h)))
    px = np.asarray(img.crop(box), dtype=float)
    # Yellow of any shade (a lit or shadowed face of the hull): red and green well above blue.
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    yellow = (r > 110) & (g > 80) & (b < 0.55 * g) & (r - b > 70)
    share = float(yellow.mean())
    print(f"hull yellow covers {share * 100:.2f} % of the 3D view ({w}x{h} screenshot)")
    small = img.resize((1456, int(1456 * h / w)), Image.LANCZOS)
    small.save(out, optimize=True)
    print(f"wrote {out}")
    if not LOW <= share <= HIGH:
        print(f"FAIL: expected {LOW * 100:.1f}–{HIGH * 100:.0f} % (camera inside the hull, or no vehicle)")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
