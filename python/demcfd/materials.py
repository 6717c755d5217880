"""Materials and contact laws (SI units).

The contact law is the linear spring–dashpot of docs/method.md §1: normal spring ``stiffness`` k,
a dashpot from the ``restitution`` e using the effective mass of each contact, a
tangential spring ``tangential_stiffness_ratio`` × k with a Coulomb slider of
``friction`` μ, and a tangential dashpot ``tangential_damping_ratio`` × the normal one.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from . import _core
from ._validate import real
from .errors import InputError


@dataclass(frozen=True)
class ContactLaw:
    """Parameters of the contact law between two materials.

    Attributes:
        stiffness: normal spring constant k [N/m], > 0.
        restitution: coefficient of restitution e of a binary impact, in (0, 1].
        friction: Coulomb friction coefficient μ [-], >= 0.
        tangential_stiffness_ratio: k_t / k [-], > 0 (seed: 1).
        tangential_damping_ratio: η_t / η [-], >= 0 (seed: 1).
    """

    stiffness: float
    restitution: float
    friction: float
    tangential_stiffness_ratio: float = 1.0
    tangential_damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        _check(self, "ContactLaw", density=1.0)


@dataclass(frozen=True)
class Material:
    """A material of particles or walls.

    Attributes:
        density: solid density ρ_s [kg/m³], > 0 (not used for walls).
        stiffness: normal spring constant k [N/m], > 0.
        restitution: coefficient of restitution e, in (0, 1].
        friction: Coulomb friction μ [-], >= 0.
        tangential_stiffness_ratio: k_t / k [-], > 0.
        tangential_damping_ratio: η_t / η [-], >= 0.
        name: a label for summaries.
        coarse_grain: coarse-grain ratio ℓ [-], >= 1 (default 1: the particles themselves).
            With ℓ > 1 each particle of this material, of diameter d, stands for ℓ³ original
            particles of diameter d / ℓ, and every other attribute is the original
            particles': the engine makes both springs ℓ times stiffer (so overlaps, e and
            the stiffness number k / (p d) stay those of the original packing) and takes the
            drag's β at d / ℓ; see docs/coarse_graining.md. Ignored for wall materials.

    Two different materials in contact use, unless a law is given for the pair, springs in
    series (k = 2 k_a k_b / (k_a + k_b)) and the means of e, μ and the ratios.
    """

    density: float
    stiffness: float
    restitution: float
    friction: float
    tangential_stiffness_ratio: float = 1.0
    tangential_damping_ratio: float = 1.0
    name: str = ""
    coarse_grain: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise InputError(f"invalid material name: {self.name!r} (allowed: a string)")
        _check(self, "Material", density=self.density)

    def coarse_grained(self, ratio: float) -> Material:
        """This material with coarse-grain ratio ``ratio`` (ℓ >= 1), every other attribute
        kept: the particles of the result stand for ℓ³ of this material's each."""
        return replace(self, coarse_grain=ratio)

    @property
    def contact_law(self) -> ContactLaw:
        """The contact-law part of the material."""
        return ContactLaw(
            self.stiffness,
            self.restitution,
            self.friction,
            self.tangential_stiffness_ratio,
            self.tangential_damping_ratio,
        )

    @classmethod
    def seed(cls) -> Material:
        """The seed powder: ρ_s = 1500 kg/m³, k = 50 N/m, e = 0.9, μ = 0.3."""
        return cls(density=1500.0, stiffness=50.0, restitution=0.9, friction=0.3, name="seed")


#: A material's contact settings, as the engine names them (rust/python/src/lib.rs).
CONTACT_KEYS = (
    "stiffness",
    "restitution",
    "friction",
    "tangential_stiffness_ratio",
    "tangential_damping_ratio",
)


def _check(law: ContactLaw | Material, name: str, density: float) -> None:
    """Numbers where numbers belong (here), then the engine's range checks, named
    ``name.key``: the one place that owns them (it refuses the same values in a scene)."""
    settings = {"density": real(f"{name}.density", density)}
    for key in CONTACT_KEYS:
        settings[key] = real(f"{name}.{key}", getattr(law, key))
    if isinstance(law, Material):
        settings["coarse_grain"] = real(f"{name}.coarse_grain", law.coarse_grain)
    _core.check_material(settings, name)
