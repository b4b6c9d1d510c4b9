"""The model-independent semantic checks of a scenario; the model's own are asked of its
spec through the scenario type's catalog (sphcli/models/registry.py)."""

from __future__ import annotations

from sphcli.scenario import limits, randomize
from sphcli.scenario.reading import shared_with
from sphcli.scenario.schema import MAX_PARTICLES, Scenario

MANY = 10**12  # particle totals beyond this are only "more than"


def semantic_errors(sc: Scenario) -> list[tuple[str, str]]:
    """Cross-key checks pydantic cannot express per field: (key path, message)."""
    spec = type(sc).catalog.spec(sc.simulation.model)
    out: list[tuple[str, str]] = []
    w, h = sc.domain.size
    if w <= 0 or h <= 0:
        out.append(("domain.size", f"expected positive width and height, got {sc.domain.size}"))
    out += foreign_keys(sc)
    if any(sc.domain.periodic) and not spec.periodic:
        out.append(("domain.periodic", f"expected [false, false] with simulation.model = "
                    f"\"{sc.simulation.model}\" (it has no periodic boundaries), got "
                    f"[{', '.join(str(v).lower() for v in sc.domain.periodic)}]"))
    twice = sorted({f for f in sc.output.fields if sc.output.fields.count(f) > 1})
    if twice:
        out.append(("output.fields", f"expected each field once, got {', '.join(twice)} "
                    "more than once"))
    out += spec.check(sc)
    for i, o in enumerate(sc.obstacles):
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            if not (x1 > x0 and y1 > y0):
                out.append((f"obstacles.{i}.region", f"expected x1 > x0 and y1 > y0, got {o.region}"))
    if not out:
        out.extend(limits.obstacle_errors(sc))
    if not out:
        out.extend(spec.check_values(sc))
    if not out:
        out.extend(randomize.range_errors(sc, lambda b: spec.block_spacing(sc, b)))
    return out


def foreign_keys(sc: Scenario) -> list[tuple[str, str]]:
    """Keys that belong to another model: declaring them is an error, so a scene never
    silently carries physics it does not run."""
    model = sc.simulation.model
    mine = set(type(sc).catalog.spec(model).owned_keys)
    out = []
    for owner in type(sc).catalog.specs():
        if owner.name == model:
            continue
        for table, key in owner.owned_keys:
            whole, shared = shared_with(mine, table, key)
            if whole:
                continue
            if key is None and shared:
                value = getattr(sc, table)
                for k in sorted(value.model_fields_set - shared if value is not None else ()):
                    out.append((f"{table}.{k}", f"expected no {table}.{k} with "
                                f"simulation.model = \"{model}\" (it belongs to model "
                                f"\"{owner.name}\")"))
            elif key is None:
                if table in sc.model_fields_set and getattr(sc, table) not in (None, []):
                    out.append((table, f"expected no [{table}] with simulation.model = "
                                f"\"{model}\" (it belongs to model \"{owner.name}\")"))
            elif key in getattr(sc, table).model_fields_set:
                out.append((f"{table}.{key}", f"expected no {table}.{key} with "
                            f"simulation.model = \"{model}\" (it belongs to model "
                            f"\"{owner.name}\")"))
    return out


def lattice_block_errors(sc: Scenario, model: str) -> list[tuple[str, str]]:
    """The [[fluid]] blocks of a model that fills them on one lattice of simulation.spacing
    (wcsph, dfsph): no per-block count or spacing, a region inside the domain that holds a
    particle, the total within MAX_PARTICLES, the domain's lattice within 4 MAX_PARTICLES
    sites."""
    from sphcli.scenario.geometry import lattice_shape

    out: list[tuple[str, str]] = []
    w, h = sc.domain.size
    dx = sc.simulation.spacing
    total = 0
    for i, b in enumerate(sc.fluid):
        x0, y0, x1, y1 = b.region
        for key in ("count", "spacing"):
            if getattr(b, key) is not None:
                out.append((f"fluid.{i}.{key}", "expected no per-block count or spacing "
                            f"with simulation.model = \"{model}\" (simulation.spacing sets "
                            "the lattice)"))
        if not (x1 > x0 and y1 > y0):
            out.append((f"fluid.{i}.region", f"expected x1 > x0 and y1 > y0, got {b.region}"))
            continue
        if w > 0 and h > 0 and not (0 <= x0 and x1 <= w and 0 <= y0 and y1 <= h):
            out.append((f"fluid.{i}.region", f"expected a region inside the domain "
                        f"[0, 0, {w:g}, {h:g}], got {b.region}"))
        if dx is not None:
            nx, ny = lattice_shape(b.region, dx)
            if nx * ny < 1:
                out.append((f"fluid.{i}.region", f"expected a region that holds at least "
                            f"one particle at simulation.spacing = {dx:g}, got {b.region}"))
            total += nx * ny
    out += total_errors(total)
    if dx is not None and w > 0 and h > 0 and (w / dx) * (h / dx) > 4 * MAX_PARTICLES:
        out.append(("simulation.spacing", f"expected a spacing that gives at most "
                    f"{4 * MAX_PARTICLES} lattice sites in the domain, got {dx:g}"))
    return out


def total_errors(total: int) -> list[tuple[str, str]]:
    if total > MAX_PARTICLES:
        got = str(total) if total <= MANY else f"more than {MANY:.0e}"
        return [("fluid", f"expected at most {MAX_PARTICLES} particles in all, got {got}")]
    return []
