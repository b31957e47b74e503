"""Top-down picture of a declared arena, with non-overlapping robot labels and a legend
(robots and their labels, the episode's metrics)."""

from __future__ import annotations

import math
from typing import Any

from hitab_cli.worlds import render as draw

MIN_SIZE = 720
FLOOR = (236, 236, 228)
WALL = (60, 60, 70)
ZONE = (190, 230, 190)
COLOURS = {"box": (170, 120, 60), "ball": (255, 140, 0), "puck": (40, 90, 200)}
ROBOTS = [(200, 40, 40), (40, 140, 60), (120, 60, 180), (0, 130, 150), (180, 120, 0)]
LEGEND_W = 260


def place_labels(anchors: list[tuple[float, float]], boxes: list[tuple[int, int]],
                 width: int, height: int) -> list[tuple[float, float]]:
    """Top-left corners for label boxes (w, h) near each anchor pixel, avoiding each other:
    below, above, right, left, then further down, whichever overlaps nothing first."""
    taken: list[tuple[float, float, float, float]] = []
    out = []
    for (ax, ay), (w, h) in zip(anchors, boxes):
        tries = [(ax - w / 2, ay + 12), (ax - w / 2, ay - 12 - h), (ax + 12, ay - h / 2),
                 (ax - 12 - w, ay - h / 2)]
        tries += [(ax - w / 2, ay + 12 + k * (h + 2)) for k in range(1, 40)]
        pick = tries[0]
        for x, y in tries:
            x = min(max(0.0, x), width - w)
            y = min(max(0.0, y), height - h)
            if not any(x < bx1 and bx0 < x + w and y < by1 and by0 < y + h
                       for bx0, by0, bx1, by1 in taken):
                pick = (x, y)
                break
        taken.append((pick[0], pick[1], pick[0] + w, pick[1] + h))
        out.append(pick)
    return out


def draw_world(world: Any, labels: dict[str, str], size: int):
    """A PIL image of an ArenaWorld: the floor at least MIN_SIZE px long, a legend beside it."""
    Image, ImageDraw, _ = draw.pil()
    hx, hy = world.arena.size[0] / 2, world.arena.size[1] / 2
    canvas = draw.Canvas((-hx, -hy, hx, hy), max(int(size), MIN_SIZE), margin=16,
                         background=FLOOR)
    for t in world.arena.things:
        if t.kind == "zone":
            (cx, cy), (w, d) = t.get("at"), t.get("size")
            canvas.polygon([(cx - w / 2, cy - d / 2), (cx + w / 2, cy - d / 2),
                            (cx + w / 2, cy + d / 2), (cx - w / 2, cy + d / 2)],
                           fill=ZONE, outline=(90, 150, 90), width=2)
            canvas.text((cx, cy + d / 2), t.name, fill=(40, 90, 40), anchor="ma")
        elif t.kind == "marker":
            canvas.circle(t.get("at"), 0.04, outline=(200, 0, 120), width=2)
            canvas.text(t.get("at"), t.name, fill=(200, 0, 120))
    from hitab_cli.worlds.arena.geometry import footprint

    for t in world.arena.things:
        if t.kind == "wall":
            canvas.polygon(footprint(t), fill=WALL)
    canvas.polygon([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)], outline=WALL, width=4)
    for o in world.objects:
        if o.held_by is not None:
            continue
        colour = COLOURS[o.group.kind]
        if o.group.kind == "box":
            poly = footprint(o.group, tuple(o.body.position), o.body.angle)
            canvas.polygon(poly, fill=colour, outline=(0, 0, 0))
        else:
            canvas.circle(tuple(o.body.position), o.radius, fill=colour, outline=(0, 0, 0))
    ids = list(world.robots)
    anchors, texts = [], []
    for i, rid in enumerate(ids):
        r = world.robots[rid]
        x, y, h = r.pose
        colour = ROBOTS[i % len(ROBOTS)]
        canvas.circle((x, y), r.radius, fill=colour, outline=(0, 0, 0), width=2)
        canvas.line([(x, y), (x + r.radius * 1.4 * math.cos(h), y + r.radius * 1.4 * math.sin(h))],
                    fill=(255, 255, 255), width=3)
        if r.held is not None:
            canvas.circle((x, y), r.held.radius * 0.8, fill=COLOURS[r.held.group.kind])
        anchors.append(canvas.px((x, y)))
        texts.append(rid)
    font = canvas.font
    boxes = [(int(canvas.draw.textlength(t, font=font)) + 6, 14) for t in texts]
    spots = place_labels(anchors, boxes, *canvas.image.size)
    for (lx, ly), (w, h), text, i in zip(spots, boxes, texts, range(len(texts))):
        canvas.draw.rectangle([lx, ly, lx + w, ly + h], fill=(255, 255, 255),
                              outline=ROBOTS[i % len(ROBOTS)])
        canvas.draw.text((lx + 3, ly + 1), text, fill=(0, 0, 0), font=font)
    return legend(canvas.image, [(rid, labels.get(rid, ""), ROBOTS[i % len(ROBOTS)])
                                 for i, rid in enumerate(ids)], world.metrics(), world.time)


def legend(image, robots: list[tuple[str, str, tuple]], metrics: dict[str, Any], time: float):
    """`image` with a legend panel on its right: each robot's colour, id and label (its
    behavior and automaton state), then the metrics."""
    Image, ImageDraw, ImageFont = draw.pil()
    w, h = image.size
    out = Image.new("RGB", (w + LEGEND_W, h), (250, 250, 250))
    out.paste(image, (0, 0))
    d = ImageDraw.Draw(out)
    font = ImageFont.load_default()
    y = 10
    d.text((w + 10, y), f"t = {time:.1f} s", fill=(0, 0, 0), font=font)
    y += 20
    d.text((w + 10, y), "robots (behavior / state)", fill=(0, 0, 0), font=font)
    y += 16
    for rid, text, colour in robots:
        d.rectangle([w + 10, y + 2, w + 20, y + 12], fill=colour)
        for k, line in enumerate(_wrap_text(f"{rid}: {text or '-'}", 36)):
            d.text((w + 26, y + 14 * k), line, fill=(0, 0, 0), font=font)
        y += 14 * len(_wrap_text(f"{rid}: {text or '-'}", 36)) + 4
        if y > h - 40:
            break
    y += 10
    d.text((w + 10, y), "metrics", fill=(0, 0, 0), font=font)
    y += 16
    for key, value in metrics.items():
        if y > h - 14:
            break
        v = f"{value:g}" if isinstance(value, float) else str(value)
        d.text((w + 10, y), f"{key} = {v}", fill=(40, 40, 40), font=font)
        y += 14
    return out


def _wrap_text(text: str, width: int) -> list[str]:
    return [text[i:i + width] for i in range(0, len(text), width)] or [""]
