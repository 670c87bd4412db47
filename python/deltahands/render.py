"""A small software renderer for DeltaHands scenes (Pillow, painter's algorithm).

It draws the table, the palm, each finger's three Delta links from the kinematics, the
platforms, the TPU tips and the task's bodies (boxes and cylinders, e.g. the cube and its
goal as a green wireframe, or the bottle and its cap, whose side faces alternate in shade so
that its turning shows), the cloth mesh (the half that moves in a fold red, the other
blue) and the cable (a tube of spheres, its ends dark; a goal curve in green) with a perspective
camera and flat shading. Pillow's 2D drawing is fast enough for training videos and
`render_mode="rgb_array"` (docs/performance.md gives the measured frame rate) and needs no GPU, display
or OpenGL.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

_CUBE_FACES = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
_LIGHT = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


def quat_matrix(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


class Renderer:
    """Perspective camera looking at `target` from `eye`; `render(state)` returns an
    (height, width, 3) uint8 image."""

    def __init__(self, width=480, height=480, eye=(0.17, -0.22, 0.16), target=(0.0, 0.0, 0.05), fov_deg=32.0):
        self.w, self.h = width, height
        eye, target = np.asarray(eye, float), np.asarray(target, float)
        f = target - eye
        f /= np.linalg.norm(f)
        r = np.cross(f, [0, 0, 1.0])
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        self.R = np.stack([r, -u, f])  # camera axes: x right, y down, z forward
        self.eye = eye
        self.focal = 0.5 * height / np.tan(np.radians(fov_deg) / 2)

    def project(self, p):
        c = (np.asarray(p) - self.eye) @ self.R.T
        z = np.maximum(c[..., 2], 1e-4)
        return np.stack([self.w / 2 + self.focal * c[..., 0] / z, self.h / 2 + self.focal * c[..., 1] / z], -1), z

    def _box(self, items, centre, rot, half, colour, outline=None, wire=False):
        pts = centre + (_CORNERS * half) @ rot.T
        uv, z = self.project(pts)
        for face in _CUBE_FACES:
            quad = pts[list(face)]
            n = np.cross(quad[1] - quad[0], quad[3] - quad[0])
            n /= np.linalg.norm(n) + 1e-12
            mid = quad.mean(0)
            if not wire and np.dot(n, mid - self.eye) >= 0:
                continue  # faces away from the camera
            shade = 0.55 + 0.45 * max(0.0, float(n @ _LIGHT))
            col = tuple(int(c * shade) for c in colour)
            items.append(
                (
                    float(z[list(face)].mean()),
                    "poly",
                    [tuple(uv[i]) for i in face],
                    None if wire else col,
                    outline or (30, 30, 30),
                )
            )

    def _cylinder(self, items, centre, rot, radius, half, colour, sides=16, stripes=True):
        a = np.linspace(0, 2 * np.pi, sides, endpoint=False)
        ring = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(sides)], 1)
        top = centre + (ring + [0, 0, half]) @ rot.T
        bot = centre + (ring - [0, 0, half]) @ rot.T
        for i in range(sides):
            j = (i + 1) % sides
            quad = np.stack([bot[i], bot[j], top[j], top[i]])
            n = np.cross(quad[1] - quad[0], quad[3] - quad[0])
            n /= np.linalg.norm(n) + 1e-12
            if np.dot(n, quad.mean(0) - self.eye) >= 0:
                continue
            shade = 0.55 + 0.45 * max(0.0, float(n @ _LIGHT))
            if stripes and i % 4 == 0:
                shade *= 0.6
            uv, z = self.project(quad)
            items.append((float(z.mean()), "poly", [tuple(p) for p in uv], tuple(int(c * shade) for c in colour), None))
        for face, sign in ((top, 1.0), (bot, -1.0)):
            n = rot @ np.array([0, 0, sign])
            if np.dot(n, face.mean(0) - self.eye) >= 0:
                continue
            shade = 0.55 + 0.45 * max(0.0, float(n @ _LIGHT))
            uv, z = self.project(face)
            items.append(
                (float(z.mean()), "poly", [tuple(p) for p in uv], tuple(int(c * shade) for c in colour), (30, 30, 30))
            )

    def _cloth(self, items, x):
        """The cloth mesh, one quad per grid cell, shaded on both sides: the half that moves
        in the fold (rows j < n/2) red, the half that stays blue."""
        n = x.shape[0]
        uv, z = self.project(x.reshape(-1, 3))
        uv, z = uv.reshape(n, n, 2), z.reshape(n, n)
        for j in range(n - 1):
            colour = (200, 60, 50) if j < n // 2 - 1 else ((170, 90, 110) if j == n // 2 - 1 else (70, 130, 190))
            for i in range(n - 1):
                q = [x[j, i], x[j, i + 1], x[j + 1, i + 1], x[j + 1, i]]
                nrm = np.cross(q[1] - q[0], q[3] - q[0])
                nrm /= np.linalg.norm(nrm) + 1e-12
                shade = 0.6 + 0.4 * abs(float(nrm @ _LIGHT))
                quv = [tuple(uv[j, i]), tuple(uv[j, i + 1]), tuple(uv[j + 1, i + 1]), tuple(uv[j + 1, i])]
                depth = float((z[j, i] + z[j + 1, i + 1]) / 2)
                items.append((depth, "poly", quv, tuple(int(c * shade) for c in colour), None))

    def _cable(self, items, x, radius):
        """The cable as a tube of shaded spheres of its `radius` (m; its two ends darker, so
        the end-to-end distance reads at a glance)."""
        uv, z = self.project(x)
        n = len(x)
        for i in range(n):
            col = (40, 40, 40) if i in (0, n - 1) else (205, 55, 40)
            items.append((float(z[i]) - radius, "ball", tuple(uv[i]), col, self.focal * radius / z[i]))

    def _goal_curve(self, items, x):
        """A goal curve on the table: a thin green line."""
        uv, z = self.project(x)
        for i in range(len(x) - 1):
            items.append(
                (float(z[i : i + 2].mean()) + 0.01, "line", [tuple(uv[i]), tuple(uv[i + 1])], (40, 160, 60), 2)
            )

    def render(self, s: dict) -> np.ndarray:
        img = Image.new("RGB", (self.w, self.h), (236, 240, 245))
        d = ImageDraw.Draw(img)
        # Table: a square of 0.3 m with a grid.
        t = 0.15
        table = np.array([[-t, -t, 0], [t, -t, 0], [t, t, 0], [-t, t, 0]])
        uv, _ = self.project(table)
        d.polygon([tuple(p) for p in uv], fill=(196, 182, 160))
        for x in np.linspace(-t, t, 7):
            a, _ = self.project(np.array([[x, -t, 0], [x, t, 0]]))
            b, _ = self.project(np.array([[-t, x, 0], [t, x, 0]]))
            d.line([tuple(a[0]), tuple(a[1])], fill=(176, 162, 140))
            d.line([tuple(b[0]), tuple(b[1])], fill=(176, 162, 140))
        items = []
        palm = np.asarray(s["palm"])
        prot = quat_matrix(palm[3:])
        ph, pt = s["palm_half"], s["palm_half_thickness"]
        self._box(items, palm[:3] + prot @ np.array([0, 0, -pt]), prot, np.array([ph, ph, pt]), (90, 110, 140))
        legs = np.asarray(s["legs"])
        tips = np.asarray(s["tips"])
        r = s["tip_radius"]
        for k in range(len(tips)):
            for carriage, joint in legs[k]:
                (a, b), z = self.project(np.stack([carriage, joint]))
                items.append((float(z.mean()), "line", [tuple(a), tuple(b)], (60, 60, 70), 3))
                (c,), zc = self.project(carriage[None])
                items.append((float(zc[0]), "dot", tuple(c), (200, 120, 40), 4))
            tri, zt = self.project(legs[k][:, 1])
            items.append((float(zt.mean()), "poly", [tuple(p) for p in tri], (70, 70, 80), (40, 40, 40)))
            (c,), zc = self.project(tips[k][None])
            rad = self.focal * r / zc[0]
            items.append((float(zc[0]) - r, "ball", tuple(c), (225, 225, 215), rad))
        for b in s["bodies"]:
            p = np.asarray(b["pose"])
            col = tuple(b["colour"])
            if b["kind"] == "box":
                if b["wire"]:
                    self._box(
                        items, p[:3], quat_matrix(p[3:]), np.asarray(b["size"]), (0, 0, 0), outline=col, wire=True
                    )
                else:
                    self._box(items, p[:3], quat_matrix(p[3:]), np.asarray(b["size"]), col)
            else:
                self._cylinder(items, p[:3], quat_matrix(p[3:]), b["size"][0], b["size"][1], col)
        if "cloth" in s:
            self._cloth(items, np.asarray(s["cloth"]))
        if "cable" in s:
            self._cable(items, np.asarray(s["cable"]), s["cable_radius"])
        if "cable_goal" in s:
            self._goal_curve(items, np.asarray(s["cable_goal"]))
        for _, kind, geom, col, extra in sorted(items, key=lambda i: -i[0]):
            if kind == "poly":
                d.polygon(geom, fill=col, outline=extra if extra is not None else col)
            elif kind == "line":
                d.line(geom, fill=col, width=extra)
            elif kind == "dot":
                x, y = geom
                d.ellipse([x - extra, y - extra, x + extra, y + extra], fill=col)
            else:
                x, y = geom
                d.ellipse([x - extra, y - extra, x + extra, y + extra], fill=(150, 150, 140))
                e = 0.8 * extra
                d.ellipse(
                    [x - e - 0.15 * extra, y - e - 0.15 * extra, x + e - 0.15 * extra, y + e - 0.15 * extra], fill=col
                )
        return np.asarray(img)
