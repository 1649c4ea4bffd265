"""The material library: what an object is made of decides how it looks, feels and behaves.

Each `Material` holds ranges; `sample_material` draws one object's properties from them. Real
materials couple their properties, and the draws keep the couplings through two latent numbers:

- grade g in [0, 1] (how dense the grade is): density rises with g. Foams get stiffer as
  E = C E_s (rho / rho_s)^2 (Gibson & Ashby, *Cellular Solids*, 2nd ed., 1997, ch. 5); rubbers
  get harder and darker with more carbon-black filler, which also makes them denser (filled
  natural rubber 930 -> 1200 kg/m^3, Shore A 40 -> 70); woods get darker from pale softwoods to
  dense hardwoods (a loose tendency: pine/birch -> walnut/mahogany); cardboard runs from thick,
  light corrugated board to thin, dense paperboard; metal picks an alloy, and the alloy fixes
  density and colour together (aluminium, steel, brass).
- finish f in [0, 1] (0 polished, 1 matte/rough): the visual roughness (gloss), the amplitude of
  the GelSight micro-texture and the friction coefficient all rise together. A matte, textured
  surface grips an elastomer better than a polished one of the same material: hysteresis
  friction grows with surface roughness (Persson, J. Chem. Phys. 115, 3840, 2001), and textured
  grips are moulded for exactly that reason.

Colour hue is drawn freely within the material's palette: a plastic's colour says nothing about
its friction, as in real objects. No property here is, or is derived from, a grasp outcome.

Sources for the ranges (typical handbook values; where a value is a modelling choice it says so):
- Densities: Engineering ToolBox "Densities of Solids" and MatWeb typical values (ABS 1040-1060,
  PP 900-910, PC 1200, PVC 1380 kg/m^3; pine 400-550, oak 600-900; Al 2700, steel 7850, brass
  8500; soda-lime glass 2500; stoneware/porcelain 2300-2400; flexible PU foam 20-120).
- Friction: Engineering ToolBox "Friction and Friction Coefficients" (dry, clean: wood 0.25-0.5,
  plastics 0.2-0.5, glass 0.4-1.0, metals 0.4-0.8, rubber 0.6-1.2). These are each material's
  own coefficient; Drake combines two surfaces as 2 mu1 mu2 / (mu1 + mu2), so against the gel
  (1.2, gelsight/pad.py) a 0.4 becomes 0.6 and a 1.0 becomes 1.09.
- Young's moduli: Engineering ToolBox "Young's Modulus" (rubber 1-10 MPa); Gent (1958)
  Shore A -> E (Shore A 40: 1.5 MPa, 70: 5.5 MPa); foams by Gibson-Ashby above with E_s = 50 MPa,
  rho_s = 1200 kg/m^3 for solid polyurethane. The hydroelastic modulus is set to the material's
  Young's modulus, the starting point Drake's hydroelastic user guide suggests.
- Restitution e (ball-drop values: glass 0.9, steel 0.6-0.8, hard plastic 0.6, wood 0.5, rubber
  0.8, cardboard 0.3, foam 0.2): the Hunt-Crossley dissipation follows from e ~ 1 - (2/3) d v at
  the contact speeds of a grasp, v = 0.1 m/s (the paper's fingers close at 80 mm/s), so
  d = 1.5 (1 - e) / v.
- Micro-texture: VDI 3400 mould textures (Ra 0.4-18 um, features 0.1-1 mm) for plastics;
  corrugated flute pitch (E flute 3.2 mm, B flute 6.5 mm) showing through the liner; wood growth
  rings 1-5 mm with sanded relief of tens of um; foam cells 0.3-1.5 mm; woven fabric threads
  0.3-1 mm; glass, glaze and polished metal below the gel's resolution.
- Gloss as glTF PBR roughness (Khronos glTF 2.0 material conventions): glass ~0.05, glaze 0.1-0.3,
  polished metal 0.15-0.5, plastics 0.2-0.7, wood 0.5-0.8, fabric and foam 0.85-1.0.
"""

from dataclasses import dataclass

import numpy as np

from drake_grasp.gelsight.texture import SurfaceTexture

# Typical speed of the contacts a grasp makes (the paper's fingers close at 80 mm/s); the
# Hunt-Crossley dissipation is fitted to the restitution at this speed.
CONTACT_SPEED_M_S = 0.1


@dataclass(frozen=True)
class Alloy:
    """One grade of a material whose grades differ discretely (metals)."""

    name: str
    density_kg_m3: float
    rgb: tuple


@dataclass(frozen=True)
class Material:
    name: str
    description: str
    density_kg_m3: tuple  # (low grade, high grade)
    mu_static: tuple  # (polished, matte) object-side Coulomb coefficient
    dynamic_ratio: float  # mu_dynamic / mu_static (kinetic is 70-90% of static in the tables)
    restitution: float
    compliant: bool
    youngs_modulus_pa: tuple | None  # (low grade, high grade); compliant materials only
    texture_kind: str
    texture_period_m: tuple  # drawn freely in this range
    texture_amplitude_m: tuple  # (polished, matte), peak to peak
    roughness: tuple  # glTF roughness (polished, matte)
    metallic: float
    alpha: float  # < 1: translucent (glass)
    palette: tuple  # ((h_lo, h_hi), (s_lo, s_hi), (v_lo, v_hi)) options, hue in degrees
    value_falls_with_grade: bool = False  # darker when denser (wood, rubber)
    wall_m: tuple | None = None  # shell wall thickness (low grade, high grade) if built hollow
    alloys: tuple = ()

    def dissipation_s_per_m(self) -> float:
        return 1.5 * (1.0 - self.restitution) / CONTACT_SPEED_M_S


_ANY_HUE = ((0.0, 360.0), (0.55, 0.95), (0.45, 0.95))

MATERIALS = {
    m.name: m
    for m in (
        Material(
            name="hard_plastic", description="moulded ABS/PP/PC: smooth to textured, rigid",
            density_kg_m3=(900.0, 1350.0), mu_static=(0.30, 0.50), dynamic_ratio=0.8,
            restitution=0.6, compliant=False, youngs_modulus_pa=None,
            texture_kind="bumps", texture_period_m=(0.3e-3, 0.8e-3),
            texture_amplitude_m=(2e-6, 40e-6), roughness=(0.2, 0.7), metallic=0.0, alpha=1.0,
            palette=(_ANY_HUE, ((0.0, 360.0), (0.0, 0.05), (0.1, 0.95))),  # colours, or black-grey-white
            wall_m=(1.0e-3, 2.5e-3),
        ),
        Material(
            name="rubber", description="filled natural/synthetic rubber, Shore A 40-70: grippy, compliant",
            density_kg_m3=(930.0, 1250.0), mu_static=(0.85, 1.15), dynamic_ratio=0.85,
            restitution=0.8, compliant=True, youngs_modulus_pa=(1.5e6, 5.5e6),
            texture_kind="ridges", texture_period_m=(1.0e-3, 3.0e-3),
            texture_amplitude_m=(50e-6, 400e-6), roughness=(0.5, 0.9), metallic=0.0, alpha=1.0,
            palette=(((0.0, 360.0), (0.0, 0.1), (0.08, 0.35)), ((0.0, 360.0), (0.5, 0.9), (0.35, 0.8))),
            value_falls_with_grade=True,
        ),
        Material(
            name="foam", description="flexible polyurethane/EVA foam: very light, soft",
            density_kg_m3=(25.0, 120.0), mu_static=(0.7, 1.0), dynamic_ratio=0.8,
            restitution=0.2, compliant=True,
            # Gibson-Ashby with E_s = 50 MPa, rho_s = 1200: 25 -> 22 kPa, 120 -> 500 kPa.
            youngs_modulus_pa=(50e6 * (25.0 / 1200.0) ** 2, 50e6 * (120.0 / 1200.0) ** 2),
            texture_kind="bumps", texture_period_m=(0.3e-3, 1.5e-3),
            texture_amplitude_m=(50e-6, 300e-6), roughness=(0.85, 1.0), metallic=0.0, alpha=1.0,
            palette=(((40.0, 60.0), (0.3, 0.8), (0.7, 0.95)), ((180.0, 330.0), (0.2, 0.6), (0.5, 0.9)),
                     ((0.0, 360.0), (0.0, 0.05), (0.3, 0.7))),
        ),
        Material(
            name="wood", description="sanded or varnished pine/beech/oak/walnut: rigid, grained",
            density_kg_m3=(400.0, 850.0), mu_static=(0.35, 0.6), dynamic_ratio=0.75,
            restitution=0.5, compliant=False, youngs_modulus_pa=None,
            texture_kind="grain", texture_period_m=(1.0e-3, 5.0e-3),
            texture_amplitude_m=(5e-6, 60e-6), roughness=(0.45, 0.85), metallic=0.0, alpha=1.0,
            palette=(((20.0, 40.0), (0.35, 0.7), (0.35, 0.85)),), value_falls_with_grade=True,
        ),
        Material(
            name="metal", description="aluminium, steel or brass, machined or brushed: dense, rigid",
            density_kg_m3=(2700.0, 8500.0), mu_static=(0.35, 0.6), dynamic_ratio=0.75,
            restitution=0.7, compliant=False, youngs_modulus_pa=None,
            texture_kind="ridges", texture_period_m=(0.05e-3, 0.3e-3),
            # metallic 0.5, not 1: the camera's renderer has no environment map to reflect, and
            # fully metallic PBR surfaces then render near-black instead of bright.
            texture_amplitude_m=(0.5e-6, 8e-6), roughness=(0.15, 0.5), metallic=0.5, alpha=1.0,
            palette=(), wall_m=(0.4e-3, 1.5e-3),
            alloys=(Alloy("aluminium", 2700.0, (0.78, 0.79, 0.81)),
                    Alloy("steel", 7850.0, (0.56, 0.57, 0.60)),
                    Alloy("brass", 8500.0, (0.80, 0.66, 0.36))),
        ),
        Material(
            name="cardboard", description="corrugated board or paperboard: light, rigid here (no crushing)",
            density_kg_m3=(150.0, 750.0), mu_static=(0.4, 0.6), dynamic_ratio=0.8,
            restitution=0.3, compliant=False, youngs_modulus_pa=None,
            texture_kind="ridges", texture_period_m=(3.2e-3, 6.5e-3),
            texture_amplitude_m=(10e-6, 80e-6), roughness=(0.7, 0.95), metallic=0.0, alpha=1.0,
            palette=(((28.0, 38.0), (0.35, 0.6), (0.55, 0.8)), ((0.0, 360.0), (0.0, 0.08), (0.8, 0.95))),
            # Thick corrugated board is the light grade, thin paperboard the dense one.
            wall_m=(4.0e-3, 1.0e-3),
        ),
        Material(
            name="glass", description="soda-lime glass: smooth, heavy, translucent",
            density_kg_m3=(2450.0, 2550.0), mu_static=(0.35, 0.5), dynamic_ratio=0.8,
            restitution=0.9, compliant=False, youngs_modulus_pa=None,
            texture_kind="none", texture_period_m=(1e-3, 1e-3),
            texture_amplitude_m=(0.0, 0.0), roughness=(0.03, 0.1), metallic=0.0, alpha=0.45,
            palette=(((80.0, 140.0), (0.05, 0.35), (0.75, 0.95)), ((25.0, 35.0), (0.5, 0.8), (0.35, 0.6)),
                     ((190.0, 220.0), (0.1, 0.5), (0.7, 0.95))),
            wall_m=(2.0e-3, 4.0e-3),
        ),
        Material(
            name="ceramic", description="glazed stoneware or porcelain: smooth, rigid, heavy walls",
            density_kg_m3=(2250.0, 2450.0), mu_static=(0.35, 0.55), dynamic_ratio=0.8,
            restitution=0.6, compliant=False, youngs_modulus_pa=None,
            texture_kind="bumps", texture_period_m=(0.5e-3, 1.5e-3),
            texture_amplitude_m=(0.5e-6, 10e-6), roughness=(0.1, 0.35), metallic=0.0, alpha=1.0,
            palette=(((0.0, 360.0), (0.0, 0.08), (0.85, 0.98)), ((0.0, 360.0), (0.25, 0.7), (0.4, 0.9))),
        ),
        Material(
            name="fabric", description="fabric-covered, stuffed: soft, matte, woven",
            density_kg_m3=(40.0, 250.0), mu_static=(0.5, 0.8), dynamic_ratio=0.8,
            restitution=0.2, compliant=True,
            # Fibre-filled cushions and cloth-covered foam: tens to a few hundred kPa (a modelling
            # choice bracketing soft foam; denser stuffing is firmer).
            youngs_modulus_pa=(4e4, 3e5),
            texture_kind="bumps", texture_period_m=(0.3e-3, 1.0e-3),
            texture_amplitude_m=(60e-6, 250e-6), roughness=(0.9, 1.0), metallic=0.0, alpha=1.0,
            palette=(((0.0, 360.0), (0.3, 0.75), (0.3, 0.85)),),
        ),
    )
}


@dataclass(frozen=True)
class MaterialSample:
    """One object's material properties, drawn from a `Material`."""

    material: str
    grade: str  # the alloy, or "" for continuous materials
    density_kg_m3: float
    mu_static: float
    mu_dynamic: float
    compliant: bool
    hydroelastic_modulus_pa: float | None
    hunt_crossley_dissipation_s_per_m: float
    wall_m: float | None  # used only if the shape is built as a shell
    texture: SurfaceTexture
    rgba: tuple
    roughness: float
    metallic: float

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d["texture"] = dict(self.texture.__dict__)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "MaterialSample":
        d = dict(d)
        texture = dict(d.pop("texture"))
        if texture.get("direction") is not None:
            texture["direction"] = tuple(texture["direction"])
        return cls(texture=SurfaceTexture(**texture), rgba=tuple(d.pop("rgba")), **d)


def material(name: str) -> Material:
    try:
        return MATERIALS[name]
    except KeyError:
        raise ValueError(f"unknown material {name!r}; choose one of: {', '.join(MATERIALS)}") from None


def _lerp(pair, t):
    return float(pair[0] + (pair[1] - pair[0]) * t)


def _hsv_to_rgb(h_deg, s, v):
    h = (h_deg % 360.0) / 60.0
    c = v * s
    x = c * (1 - abs(h % 2 - 1))
    r, g, b = [(c, x, 0), (x, c, 0), (0, c, x), (0, x, c), (x, 0, c), (c, 0, x)][int(h) % 6]
    m = v - c
    return (r + m, g + m, b + m)


def sample_material(name: str, rng: np.random.Generator, *, texture_seed: int) -> MaterialSample:
    """Draws one object's coupled properties (see the module docstring for the couplings)."""
    mat = material(name)
    grade = float(rng.uniform())
    finish = float(rng.uniform())
    grade_name = ""
    if mat.alloys:
        alloy = mat.alloys[int(grade * len(mat.alloys)) % len(mat.alloys)]
        grade_name, density, rgb = alloy.name, alloy.density_kg_m3, alloy.rgb
        # Brushed (matte) metal reads a little darker than polished.
        rgb = tuple(float(np.clip(c * (1.0 - 0.12 * finish), 0, 1)) for c in rgb)
        # Alloys are discrete: the grade number only picked one, so redraw it for the wall.
        grade = float(rng.uniform())
    else:
        density = _lerp(mat.density_kg_m3, grade)
        (h_lo, h_hi), (s_lo, s_hi), (v_lo, v_hi) = mat.palette[int(rng.integers(len(mat.palette)))]
        hue = rng.uniform(h_lo, h_hi)
        sat = rng.uniform(s_lo, s_hi)
        if mat.value_falls_with_grade:
            val = _lerp((v_hi, v_lo), grade) * rng.uniform(0.92, 1.0)
        else:
            val = rng.uniform(v_lo, v_hi)
        rgb = _hsv_to_rgb(hue, sat, val)
    modulus = None
    if mat.compliant:
        # Log-interpolated: moduli span decades. Foam follows Gibson-Ashby in density directly.
        lo, hi = mat.youngs_modulus_pa
        if mat.name == "foam":
            modulus = 50e6 * (density / 1200.0) ** 2
        else:
            modulus = float(np.exp(_lerp((np.log(lo), np.log(hi)), grade)))
    mu_static = _lerp(mat.mu_static, finish)
    texture = SurfaceTexture(
        kind=mat.texture_kind,
        period_m=float(rng.uniform(*mat.texture_period_m)),
        amplitude_m=_lerp(mat.texture_amplitude_m, finish),
        seed=int(texture_seed),
    )
    return MaterialSample(
        material=mat.name,
        grade=grade_name,
        density_kg_m3=float(density),
        mu_static=mu_static,
        mu_dynamic=mu_static * mat.dynamic_ratio,
        compliant=mat.compliant,
        hydroelastic_modulus_pa=modulus,
        hunt_crossley_dissipation_s_per_m=mat.dissipation_s_per_m(),
        wall_m=None if mat.wall_m is None else _lerp(mat.wall_m, grade),
        texture=texture,
        rgba=(*[float(c) for c in rgb], float(mat.alpha)),
        roughness=_lerp(mat.roughness, finish),
        metallic=float(mat.metallic),
    )
