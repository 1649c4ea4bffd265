"""The material library: what an object is made of decides how it looks, feels and behaves.

Each `Material` holds ranges; `sample_material` draws one object's properties from them. Real
materials couple some of their properties, and the draws keep those couplings through a latent
grade:

- grade g in [0, 1] (how dense the grade is): density rises with g. Foams get stiffer as
  E = C E_s (rho / rho_s)^2 (Gibson & Ashby, *Cellular Solids*, 2nd ed., 1997, ch. 5); rubbers
  get harder and darker with more carbon-black filler, which also makes them denser (filled
  natural rubber 930 -> 1200 kg/m^3, Shore A 40 -> 70); woods get darker from pale softwoods to
  dense hardwoods (a loose tendency: pine/birch -> walnut/mahogany); cardboard runs from thick,
  light corrugated board to thin, dense paperboard; metal picks an alloy, and the alloy fixes
  density and colour together (aluminium, steel, brass).

The surface is three finishes in [0, 1], one per property, each placing its property within the
material's range: friction's (mu_static, low to high), the micro-texture's (the GelSight relief's
peak-to-peak amplitude, smooth to textured) and the gloss's (the visual roughness, polished to
matte; brushed metal also reads a little darker). They are drawn independently by default: no
published measurement we found gives one sign to the relation between a surface's friction against
a soft pad and its roughness within a material (docs/decisions.md, "Object properties drawn
independently"), and a shared finish would hand touch, through the imprint's relief, an exact
readout of the property that decides slip. `coupling` (the catalog's `PROPERTY_COUPLING`, in
[0, 1]) sets how far the texture and gloss finishes follow friction's, through a Gaussian copula:
with u_mu friction's finish and e an independent standard normal per property,

    finish = Phi(c * Phi^-1(u_mu) + sqrt(1 - c^2) * e)

so each finish stays uniform on [0, 1] at any c (the properties' ranges and spreads do not
change), their rank correlation with u_mu is (6 / pi) asin(c / 2) (0 at c = 0, 0.48 at c = 0.5),
and c = 1 is one finish for all three, the relation the catalog had before issue 15 (draw for
draw the same objects).

Colour hue is drawn freely within the material's palette: a plastic's colour says nothing about
its friction, as in real objects. No property here is, or is derived from, a grasp outcome.

The ranges themselves, each with its unit and its source (handbook values, or why it is a
modelling choice), are data: materials.yaml beside this module, read by `load_materials`.
"""

import math
import numbers
from dataclasses import dataclass
from pathlib import Path
from statistics import NormalDist

import numpy as np
import yaml

from drake_grasp.gelsight.texture import TEXTURE_KINDS, SurfaceTexture
from drake_grasp.kinect_noise import NirSurface

# Typical speed of the contacts a grasp makes (the paper's fingers close at 80 mm/s); the
# Hunt-Crossley dissipation is fitted to the restitution at this speed.
CONTACT_SPEED_M_S = 0.1
# Solid polyurethane, the E_s and rho_s of Gibson-Ashby's foam law E = E_s (rho / rho_s)^2.
FOAM_SOLID_MODULUS_PA = 50e6
FOAM_SOLID_DENSITY_KG_M3 = 1200.0


@dataclass(frozen=True)
class Alloy:
    """One grade of a material whose grades differ discretely (metals)."""

    name: str
    density_kg_m3: float
    rgb: tuple


@dataclass(frozen=True)
class Material:
    """One material's ranges (materials.yaml says what each is and where it comes from)."""

    name: str
    description: str
    density_kg_m3: tuple  # (low grade, high grade)
    mu_static: tuple  # (low, high) object-side Coulomb coefficient, placed by its own finish
    dynamic_ratio: float  # mu_dynamic / mu_static (kinetic is 70-90% of static in the tables)
    restitution: float
    compliant: bool
    youngs_modulus_pa: tuple | None  # (low grade, high grade); compliant materials only
    texture_kind: str
    texture_period_m: tuple  # drawn freely in this range
    texture_amplitude_m: tuple  # (smooth, textured), peak to peak, placed by its own finish
    roughness: tuple  # glTF roughness (polished, matte), placed by the gloss finish
    metallic: float
    alpha: float  # < 1: translucent (glass)
    palette: tuple  # ((h_lo, h_hi), (s_lo, s_hi), (v_lo, v_hi)) options, hue in degrees
    value_falls_with_grade: bool = False  # darker when denser (wood, rubber)
    wall_m: tuple | None = None  # shell wall thickness (low grade, high grade) if built hollow
    alloys: tuple = ()
    # How it returns the Kinect's 850 nm light (kinect_noise.py): diffuse reflectance (a black
    # object, a light one), mirror-like fraction (polished, matte: the gloss finish), transmitted
    # fraction.
    nir_reflectance: tuple = (0.5, 0.5)
    nir_specular: tuple = (0.0, 0.0)
    nir_transmittance: float = 0.0

    def dissipation_s_per_m(self) -> float:
        return 1.5 * (1.0 - self.restitution) / CONTACT_SPEED_M_S


class MaterialsFileError(ValueError):
    """A materials file that cannot be read as a library; the message names the file and field."""


def _number(value, where):
    # bool is an int to Python, but `alpha: yes` is a mistake, not 1.0.
    if isinstance(value, bool) or not isinstance(value, int | float):
        hint = ""
        if isinstance(value, str):
            hint = " (YAML reads 2e-6 or 1.5e6 as text: write 2.0e-6, 1.5e+6)"
        raise MaterialsFileError(f"{where}: expected a number, got {value!r}{hint}")
    return float(value)


def _numbers(value, where, count):
    if not isinstance(value, list) or len(value) != count:
        raise MaterialsFileError(f"{where}: expected a list of {count} numbers, got {value!r}")
    return tuple(_number(v, f"{where}[{i}]") for i, v in enumerate(value))


def _pair(value, where):
    return _numbers(value, where, 2)


def _pair_or_null(value, where):
    return None if value is None else _pair(value, where)


def _of_type(kind, expected):
    def read(value, where):
        if not isinstance(value, kind):
            raise MaterialsFileError(f"{where}: expected {expected}, got {value!r}")
        return value
    return read


_flag = _of_type(bool, "true or false")
_text = _of_type(str, "text")
_list = _of_type(list, "a list")


def _texture_kind(value, where):
    if value not in TEXTURE_KINDS:
        raise MaterialsFileError(f"{where}: expected one of {', '.join(TEXTURE_KINDS)}, got {value!r}")
    return value


def _hsv_ranges(option, where):
    if not isinstance(option, list) or len(option) != 3:
        raise MaterialsFileError(f"{where}: expected [[h_lo, h_hi], [s_lo, s_hi], [v_lo, v_hi]], got {option!r}")
    return tuple(_pair(rng, f"{where}[{j}]") for j, rng in enumerate(option))


def _palette(value, where):
    return tuple(_hsv_ranges(option, f"{where}[{i}]") for i, option in enumerate(_list(value, where)))


def _rgb(value, where):
    return _numbers(value, where, 3)


_ALLOY_FIELDS = {"name": _text, "density_kg_m3": _number, "rgb": _rgb}


def _alloys(value, where):
    entries = _list(value, where)
    return tuple(Alloy(**_fields(entry, f"{where}[{i}]", _ALLOY_FIELDS, optional=()))
                 for i, entry in enumerate(entries))


def _fraction(value, where):
    number = _number(value, where)
    if not 0.0 <= number <= 1.0:
        raise MaterialsFileError(f"{where}: expected a fraction in [0, 1], got {number}")
    return number


def _fraction_pair(value, where):
    pair = _pair(value, where)
    for i, number in enumerate(pair):
        _fraction(number, f"{where}[{i}]")
    return pair


# How each field of a `Material` is read (lists become the tuples the code indexes).
_MATERIAL_FIELDS = {
    "description": _text, "density_kg_m3": _pair, "mu_static": _pair, "dynamic_ratio": _number,
    "restitution": _number, "compliant": _flag, "youngs_modulus_pa": _pair_or_null,
    "texture_kind": _texture_kind, "texture_period_m": _pair, "texture_amplitude_m": _pair,
    "roughness": _pair, "metallic": _number, "alpha": _number, "palette": _palette,
    "value_falls_with_grade": _flag, "wall_m": _pair_or_null, "alloys": _alloys,
    "nir_reflectance": _fraction_pair, "nir_specular": _fraction_pair, "nir_transmittance": _fraction,
}
# Those a material may leave out (the dataclass defaults apply).
_OPTIONAL_FIELDS = ("value_falls_with_grade", "wall_m", "alloys")


def _fields(entry, where, readers, optional):
    if not isinstance(entry, dict):
        raise MaterialsFileError(f"{where}: expected a mapping of fields, got {entry!r}")
    unknown = [key for key in entry if key not in readers]
    if unknown:
        raise MaterialsFileError(f"{where}: unknown field {unknown[0]!r}; expected: {', '.join(readers)}")
    missing = [key for key in readers if key not in entry and key not in optional]
    if missing:
        raise MaterialsFileError(f"{where}: field {missing[0]!r} is missing")
    return {key: readers[key](value, f"{where}, field {key!r}") for key, value in entry.items()}


def load_materials(path: Path) -> dict:
    """The material library in `path` (YAML, see materials.yaml): {name: Material}, in file order.

    Raises MaterialsFileError, naming the file, the material and the field, on anything that
    is not a well-formed library."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise MaterialsFileError(f"{path}: cannot read the material library: {error}") from error
    if not isinstance(data, dict) or not data:
        raise MaterialsFileError(f"{path}: expected a mapping of material names to their fields")
    library = {}
    for name, entry in data.items():
        where = f"{path}: material {name!r}"
        mat = Material(name=_text(name, where), **_fields(entry, where, _MATERIAL_FIELDS, _OPTIONAL_FIELDS))
        if mat.compliant != (mat.youngs_modulus_pa is not None):
            raise MaterialsFileError(f"{where}, field 'youngs_modulus_pa': a compliant material needs "
                                     "[low, high], a rigid one null")
        if not mat.palette and not mat.alloys:
            raise MaterialsFileError(f"{where}, field 'palette': empty, and no alloys give the colour")
        library[name] = mat
    return library


MATERIALS_FILE = Path(__file__).resolve().with_name("materials.yaml")

MATERIALS = load_materials(MATERIALS_FILE)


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


def nir_surface(sample: MaterialSample) -> NirSurface:
    """How an object returns the Kinect's 850 nm light, from its drawn properties (no new draw,
    so the catalog's objects stay what they were). Its colour places it between the material's
    dark and light reflectance: only a dark, unsaturated (black, grey) colour is taken as the
    carbon black that also absorbs the near-IR; a saturated colour's dye is transparent there
    (materials.yaml). Its gloss finish, read back from its roughness, places its mirror-like share."""
    mat = material(sample.material)
    rgb = np.asarray(sample.rgba[:3], float)
    value = float(rgb.max())
    saturation = float((rgb.max() - rgb.min()) / value) if value > 0 else 0.0
    lightness = 1.0 - (1.0 - value) * (1.0 - saturation)
    low, high = mat.roughness
    finish = float(np.clip((sample.roughness - low) / (high - low), 0.0, 1.0)) if high > low else 0.0
    return NirSurface(reflectance=_lerp(mat.nir_reflectance, lightness), specular=_lerp(mat.nir_specular, finish),
                      transmittance=float(mat.nir_transmittance))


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


def check_coupling(value) -> float:
    """`value` as a property coupling: a number in [0, 1] (see the module docstring); ValueError
    otherwise, naming the value."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) \
            or not 0.0 <= value <= 1.0:
        raise ValueError(f"property_coupling must be a number in [0, 1] (0: friction, micro-texture and "
                         f"gloss drawn independently; 1: one finish sets all three), got {value!r}")
    return float(value)


_NORMAL = NormalDist()


def _follow(finish: float, noise: float, coupling: float) -> float:
    """A finish whose rank correlation with `finish` is set by `coupling` (the Gaussian copula of
    the module docstring); `noise` is its own standard normal draw."""
    if coupling == 1.0:
        return finish  # the copula's limit, exactly (no round trip through Phi)
    z = _NORMAL.inv_cdf(min(max(finish, 1e-12), 1.0 - 1e-12))  # uniform() may return 0.0
    return _NORMAL.cdf(coupling * z + math.sqrt(1.0 - coupling * coupling) * noise)


def _metal_grade(mat: Material, grade: float, gloss_finish: float, rng: np.random.Generator):
    """(alloy name, wall grade, density, rgb) of a metal: `grade` picks one of its alloys."""
    alloy = mat.alloys[int(grade * len(mat.alloys)) % len(mat.alloys)]
    # Brushed (matte) metal reads a little darker than polished.
    rgb = tuple(float(np.clip(c * (1.0 - 0.12 * gloss_finish), 0, 1)) for c in alloy.rgb)
    # Alloys are discrete: the grade number only picked one, so redraw it for the wall.
    return alloy.name, float(rng.uniform()), alloy.density_kg_m3, rgb


def _graded_colour(mat: Material, grade: float, rng: np.random.Generator):
    """(density, rgb) of a non-metal: the density follows `grade`, the colour is drawn from the
    palette (its value falling with the grade where the material says so)."""
    density = _lerp(mat.density_kg_m3, grade)
    (h_lo, h_hi), (s_lo, s_hi), (v_lo, v_hi) = mat.palette[int(rng.integers(len(mat.palette)))]
    hue = rng.uniform(h_lo, h_hi)
    sat = rng.uniform(s_lo, s_hi)
    if mat.value_falls_with_grade:
        val = _lerp((v_hi, v_lo), grade) * rng.uniform(0.92, 1.0)
    else:
        val = rng.uniform(v_lo, v_hi)
    return density, _hsv_to_rgb(hue, sat, val)


def _hydroelastic_modulus_pa(mat: Material, grade: float, density: float) -> float | None:
    """A compliant material's modulus (None for a rigid one)."""
    if not mat.compliant:
        return None
    # Log-interpolated: moduli span decades. Foam follows Gibson-Ashby in density directly.
    lo, hi = mat.youngs_modulus_pa
    if mat.name == "foam":
        return FOAM_SOLID_MODULUS_PA * (density / FOAM_SOLID_DENSITY_KG_M3) ** 2
    return float(np.exp(_lerp((np.log(lo), np.log(hi)), grade)))


def sample_material(name: str, rng: np.random.Generator, *, texture_seed: int,
                    property_rng: np.random.Generator, coupling: float) -> MaterialSample:
    """Draws one object's properties (see the module docstring for the couplings).

    `rng` draws grade, friction's finish, colour and texture period, in that order; `property_rng`,
    a second stream of the object's seed, draws the texture's and then the gloss's noise (two
    standard normals, whatever the coupling). So the coupling changes an object's texture amplitude,
    roughness and (metal) shade and nothing else, and everything `rng` draws after this call (the
    shape) is the same at any coupling."""
    mat = material(name)
    coupling = check_coupling(coupling)
    grade = float(rng.uniform())
    finish = float(rng.uniform())  # friction's
    texture_noise, gloss_noise = (float(x) for x in property_rng.standard_normal(2))
    texture_finish = _follow(finish, texture_noise, coupling)
    gloss_finish = _follow(finish, gloss_noise, coupling)
    grade_name = ""
    if mat.alloys:
        grade_name, grade, density, rgb = _metal_grade(mat, grade, gloss_finish, rng)
    else:
        density, rgb = _graded_colour(mat, grade, rng)
    mu_static = _lerp(mat.mu_static, finish)
    texture = SurfaceTexture(
        kind=mat.texture_kind,
        period_m=float(rng.uniform(*mat.texture_period_m)),
        amplitude_m=_lerp(mat.texture_amplitude_m, texture_finish),
        seed=int(texture_seed),
    )
    return MaterialSample(
        material=mat.name,
        grade=grade_name,
        density_kg_m3=float(density),
        mu_static=mu_static,
        mu_dynamic=mu_static * mat.dynamic_ratio,
        compliant=mat.compliant,
        hydroelastic_modulus_pa=_hydroelastic_modulus_pa(mat, grade, density),
        hunt_crossley_dissipation_s_per_m=mat.dissipation_s_per_m(),
        wall_m=None if mat.wall_m is None else _lerp(mat.wall_m, grade),
        texture=texture,
        rgba=(*[float(c) for c in rgb], float(mat.alpha)),
        roughness=_lerp(mat.roughness, gloss_finish),
        metallic=float(mat.metallic),
    )
