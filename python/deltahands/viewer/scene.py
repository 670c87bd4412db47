"""The 3D scene of one env, drawn with viser from the state dict that the software renderer
also draws (``batch.render_state(i)``, documented in ``deltahands/render.py``).

Nodes are created on the first frame of a scene and then only moved: bodies by their pose,
the links, platforms, cloth and cable by new vertex arrays, so a frame costs one small
message per node. Colours follow the software renderer's, so GIFs and the live view agree.
"""

from __future__ import annotations

import numpy as np

#: Scene-tree names of the hand's nodes (the browser test hides them to see the hand).
HAND = "/hand"
_TABLE = (196, 182, 160)
_PALM = (90, 110, 140)
_LINK = (60, 60, 70)
_CARRIAGE = (200, 120, 40)
_PLATFORM = (70, 70, 80)
_TIP = (225, 225, 215)
_CLOTH = ((200, 60, 50), (70, 130, 190))
_CABLE, _CABLE_END, _GOAL = (205, 55, 40), (40, 40, 40), (40, 160, 60)


def _sphere(radius: float, subdivisions: int = 2):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.uint32)


def _grid_faces(n: int, rows: range) -> np.ndarray:
    """Two triangles per cell of an n x n particle grid, for cell rows `rows`."""
    f = []
    for j in rows:
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i
            f += [(a, b, c), (a, c, d)]
    return np.asarray(f, np.uint32).reshape(-1, 3)


def tube(points: np.ndarray, radius: float, sides: int = 8):
    """Vertices and faces of a tube of `radius` along a polyline (parallel-transported
    rings, so the tube does not twist where the cable bends)."""
    p = np.asarray(points, float)
    n = len(p)
    t = np.gradient(p, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True) + 1e-12
    ref = np.array([0.0, 0.0, 1.0]) if abs(t[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(t[0], ref)
    u /= np.linalg.norm(u)
    us = np.empty_like(p)
    for i in range(n):
        u = u - (u @ t[i]) * t[i]
        u /= np.linalg.norm(u) + 1e-12
        us[i] = u
    vs = np.cross(t, us)
    a = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    ring = np.cos(a)[None, :, None] * us[:, None, :] + np.sin(a)[None, :, None] * vs[:, None, :]
    verts = (p[:, None, :] + radius * ring).reshape(-1, 3)
    i, k = np.meshgrid(np.arange(n - 1), np.arange(sides), indexing="ij")
    a0, a1 = i * sides + k, i * sides + (k + 1) % sides
    b0, b1 = a0 + sides, a1 + sides
    faces = np.concatenate([np.stack([a0, b0, b1], -1), np.stack([a0, b1, a1], -1)]).reshape(-1, 3)
    return verts.astype(np.float32), faces.astype(np.uint32)


class SceneDrawer:
    """Draws render states into a viser scene (``server.scene``). `draw(state)` creates the
    nodes of a new kind of scene and moves the existing ones."""

    def __init__(self, scene):
        self.scene = scene
        self.nodes: dict = {}
        self.signature = None
        self.hand_visible = True

    def clear(self) -> None:
        for key, h in self.nodes.items():
            if key != HAND and key in ("palm", "links", "carriages", "platforms", "tips"):
                continue  # children of the hand's frame, removed with it
            for x in h if isinstance(h, list) else [h]:
                x.remove()
        self.nodes = {}
        self.signature = None

    @staticmethod
    def _signature(s: dict):
        bodies = tuple((b["kind"], bool(b["wire"]), tuple(np.round(b["size"], 6))) for b in s["bodies"])
        return (
            len(s["tips"]),
            float(s["palm_half"]),
            float(s["tip_radius"]),
            bodies,
            np.shape(s.get("cloth")),
            np.shape(s.get("cable")),
            np.shape(s.get("cable_goal")),
        )

    def set_hand_visible(self, visible: bool) -> None:
        """Show or hide the palm, links, platforms and tips (the browser test's reference
        screenshot hides them)."""
        self.hand_visible = bool(visible)
        if HAND in self.nodes:
            self.nodes[HAND].visible = self.hand_visible

    def _build(self, s: dict) -> None:
        sc = self.scene
        self.clear()
        n = len(s["tips"])
        t = 0.15
        nd = self.nodes
        nd["table"] = sc.add_box("/table", dimensions=(2 * t, 2 * t, 0.004), color=_TABLE, position=(0, 0, -0.002))
        ticks = np.linspace(-t, t, 7)
        grid = [[(x, -t, 0.0002), (x, t, 0.0002)] for x in ticks] + [[(-t, x, 0.0002), (t, x, 0.0002)] for x in ticks]
        nd["grid"] = sc.add_line_segments(
            "/table_grid",
            np.asarray(grid, np.float32),
            colors=(176, 162, 140),
            thickness=1.0,
            thickness_units="screen",
        )
        nd[HAND] = sc.add_frame(HAND, show_axes=False, visible=self.hand_visible)
        ph = float(s["palm_half"])
        nd["palm"] = sc.add_box(f"{HAND}/palm", dimensions=(2 * ph, 2 * ph, 0.01), color=_PALM)
        nd["links"] = sc.add_line_segments(
            f"{HAND}/links",
            np.zeros((3 * n, 2, 3), np.float32),
            colors=_LINK,
            thickness=0.0016,
            thickness_units="world",
        )
        nd["carriages"] = sc.add_point_cloud(
            f"{HAND}/carriages",
            np.zeros((3 * n, 3), np.float32),
            colors=_CARRIAGE,
            point_size=0.0025,
            point_shape="circle",
        )
        faces = np.arange(3 * n, dtype=np.uint32).reshape(n, 3)
        nd["platforms"] = sc.add_mesh_simple(
            f"{HAND}/platforms",
            np.zeros((3 * n, 3), np.float32),
            faces,
            color=_PLATFORM,
            side="double",
            flat_shading=True,
        )
        v, f = _sphere(float(s["tip_radius"]))
        nd["tips"] = sc.add_batched_meshes_simple(
            f"{HAND}/tips",
            v,
            f,
            batched_wxyzs=np.tile([1.0, 0, 0, 0], (n, 1)),
            batched_positions=np.zeros((n, 3)),
            batched_colors=np.asarray(_TIP, np.uint8),
        )
        bodies = []
        for k, b in enumerate(s["bodies"]):
            col = tuple(int(c) for c in b["colour"])
            if b["kind"] == "box":
                h = sc.add_box(
                    f"/bodies/{k}", dimensions=tuple(2 * np.asarray(b["size"])), color=col, wireframe=bool(b["wire"])
                )
            else:
                # A cylinder along its local z (the renderer's convention and viser's).
                h = sc.add_cylinder(
                    f"/bodies/{k}",
                    radius=float(b["size"][0]),
                    height=2 * float(b["size"][1]),
                    color=col,
                    radial_segments=24,
                )
            bodies.append(h)
        nd["bodies"] = bodies
        if "cloth" in s:
            m = np.shape(s["cloth"])[0]
            zero = np.zeros((m * m, 3), np.float32)
            # The half that moves in a fold red, the half that stays blue.
            nd["cloth"] = [
                sc.add_mesh_simple(
                    "/cloth/moving", zero, _grid_faces(m, range(0, m // 2)), color=_CLOTH[0], side="double"
                ),
                sc.add_mesh_simple(
                    "/cloth/staying", zero, _grid_faces(m, range(m // 2, m - 1)), color=_CLOTH[1], side="double"
                ),
            ]
        if "cable" in s:
            v, f = tube(np.asarray(s["cable"]), 0.0035)
            nd["cable"] = sc.add_mesh_simple("/cable/tube", v, f, color=_CABLE)
            ev, ef = _sphere(0.0037, 1)
            nd["cable_ends"] = sc.add_batched_meshes_simple(
                "/cable/ends",
                ev,
                ef,
                batched_wxyzs=np.tile([1.0, 0, 0, 0], (2, 1)),
                batched_positions=np.zeros((2, 3)),
                batched_colors=np.asarray(_CABLE_END, np.uint8),
            )
        if "cable_goal" in s and len(s["cable_goal"]) > 1:
            g = np.asarray(s["cable_goal"], np.float32)
            nd["cable_goal"] = sc.add_line_segments(
                "/cable/goal", np.stack([g[:-1], g[1:]], 1), colors=_GOAL, thickness=3.0, thickness_units="screen"
            )
        self.signature = self._signature(s)

    def draw(self, s: dict) -> None:
        """Show render state `s` (call inside ``server.atomic()`` for one update)."""
        if self._signature(s) != self.signature:
            self._build(s)
        nd = self.nodes
        palm = np.asarray(s["palm"], float)
        from ..render import quat_matrix

        rot = quat_matrix(palm[3:])
        nd["palm"].position = palm[:3] + rot @ np.array([0.0, 0.0, -0.005])
        nd["palm"].wxyz = palm[3:]
        legs = np.asarray(s["legs"], np.float32)  # (N, 3, 2, 3): carriage, joint per link
        nd["links"].points = legs.reshape(-1, 2, 3)
        nd["carriages"].points = legs[:, :, 0].reshape(-1, 3)
        nd["platforms"].vertices = legs[:, :, 1].reshape(-1, 3)
        nd["tips"].batched_positions = np.asarray(s["tips"], np.float32)
        for h, b in zip(nd["bodies"], s["bodies"], strict=False):
            p = np.asarray(b["pose"], float)
            h.position, h.wxyz = p[:3], p[3:]
        if "cloth" in nd:
            x = np.asarray(s["cloth"], np.float32).reshape(-1, 3)
            for h in nd["cloth"]:
                h.vertices = x
        if "cable" in nd:
            c = np.asarray(s["cable"], float)
            nd["cable"].vertices = tube(c, 0.0035)[0]
            nd["cable_ends"].batched_positions = c[[0, -1]].astype(np.float32)
