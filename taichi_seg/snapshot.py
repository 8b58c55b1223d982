"""Snapshots: numpy copies of a simulation's state and energy books at one instant.

A :class:`Snapshot` is what the engine hands to everything downstream (recording, analysis,
rendering, the viewer), so those parts never touch Taichi. Arrays are indexed by replica first.
All quantities are in SI units and in the frame co-moving with the plate (MODEL.md section 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Dissipation channels of the energy books, in the order the engine stores them.
DISSIPATION_CHANNELS = ("normal", "tangential", "walls", "substrate", "rolling", "absorbed")


@dataclass(frozen=True)
class Snapshot:
    """State of R replicas of N sphere slots at simulated time ``time``.

    Attributes:
        time: simulated time t [s] (the drive phase is omega t).
        step: number of steps taken since t = 0.
        position: (R, N, 2) float [m], centres in the plate frame, 0 <= x <= L, 0 <= y <= W.
        velocity: (R, N, 2) float [m s^-1], relative to the plate.
        angular_velocity: (R, N, 3) float [rad s^-1], (omega_x, omega_y, omega_z).
        species: (R, N) int8: 0 smooth (light), 1 rough (dark), -1 empty slot.
        rolling: (R, N) bool: contact point stuck to the plate (not sliding) after the last step.
        active: (R, N) bool: the sphere takes part (False for empty slots and absorbed spheres).
        kinetic: (R,) [J] translational + rotational kinetic energy (plate frame).
        elastic: (R,) [J] energy stored in the pair and wall springs now.
        work_drive: (R,) [J] work done on the spheres by the plate's pseudo-force since t = 0.
        work_gravity: (R,) [J] work done by gravity along the hill's slopes (and a tilted plate's,
            MODEL.md 3.5) since t = 0.
        dissipation: channel -> (R,) [J], cumulative since t = 0 (see DISSIPATION_CHANNELS).
        initial_energy: (R,) [J] kinetic + elastic energy when the books were last reset.
        load_lifts: (R,) int, with contact.vertical_friction only (else None): sphere-steps since
            the books were reset at which the contacts' upward friction exceeded the substrate
            load, which was then held at zero (MODEL.md 4.3; the hop is not followed).
    """

    time: float
    step: int
    position: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    species: np.ndarray
    rolling: np.ndarray
    active: np.ndarray
    kinetic: np.ndarray
    elastic: np.ndarray
    work_drive: np.ndarray
    work_gravity: np.ndarray
    dissipation: dict = field(default_factory=dict)
    initial_energy: np.ndarray | None = None
    load_lifts: np.ndarray | None = None

    @property
    def n_replicas(self) -> int:
        return int(self.position.shape[0])

    @property
    def n_slots(self) -> int:
        return int(self.position.shape[1])

    @property
    def energy(self) -> np.ndarray:
        """Mechanical energy E = kinetic + elastic, (R,) [J]."""
        return self.kinetic + self.elastic

    @property
    def total_dissipation(self) -> np.ndarray:
        """Sum over channels, (R,) [J]."""
        return sum(self.dissipation[c] for c in DISSIPATION_CHANNELS)

    @property
    def energy_residual(self) -> np.ndarray:
        """work in - (change in energy + dissipation), (R,) [J]: zero for exact books."""
        e0 = self.initial_energy if self.initial_energy is not None else 0.0
        return self.work_drive + self.work_gravity - (self.energy - e0) - self.total_dissipation

    def count_left_of(self, x: float) -> np.ndarray:
        """(R, 2) int: spheres of each species with centre x < ``x`` [m] (C2 counting)."""
        left = (self.position[..., 0] < x) & (self.species >= 0)
        return np.stack([(left & (self.species == s)).sum(axis=1) for s in (0, 1)], axis=1)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Flat dict of arrays (for ``np.savez``); :meth:`from_arrays` inverts it."""
        out = {
            "time": np.asarray(self.time), "step": np.asarray(self.step),
            "position": self.position, "velocity": self.velocity,
            "angular_velocity": self.angular_velocity, "species": self.species,
            "rolling": self.rolling, "active": self.active, "kinetic": self.kinetic,
            "elastic": self.elastic, "work_drive": self.work_drive, "work_gravity": self.work_gravity,
        }
        for c in DISSIPATION_CHANNELS:
            out[f"dissipation_{c}"] = self.dissipation[c]
        if self.initial_energy is not None:
            out["initial_energy"] = self.initial_energy
        if self.load_lifts is not None:
            out["load_lifts"] = self.load_lifts
        return out

    @classmethod
    def from_arrays(cls, a) -> "Snapshot":
        """Inverse of :meth:`to_arrays` (accepts an ``NpzFile`` or a dict)."""
        return cls(
            time=float(a["time"]), step=int(a["step"]), position=np.asarray(a["position"]),
            velocity=np.asarray(a["velocity"]), angular_velocity=np.asarray(a["angular_velocity"]),
            species=np.asarray(a["species"]), rolling=np.asarray(a["rolling"]),
            active=np.asarray(a["active"]), kinetic=np.asarray(a["kinetic"]),
            elastic=np.asarray(a["elastic"]), work_drive=np.asarray(a["work_drive"]),
            work_gravity=np.asarray(a["work_gravity"]),
            dissipation={c: np.asarray(a[f"dissipation_{c}"]) for c in DISSIPATION_CHANNELS},
            initial_energy=np.asarray(a["initial_energy"]) if "initial_energy" in a else None,
            load_lifts=np.asarray(a["load_lifts"]) if "load_lifts" in a else None,
        )
