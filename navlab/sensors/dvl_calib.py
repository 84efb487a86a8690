"""The calibration state blocks of a bottom-tracking DVL, made by name (navlab extension).

A DVL's scale-factor error, mounting misalignment and uncompensated lever arm are state blocks
of their own (:class:`navlab.sensors.base.StateBlock`, ``kind = "calibration"``), read by that
DVL's measurement model (:func:`navlab.sensors.dvl.calibrated_velocity_rows`).
:func:`calibration_blocks` declares the three for the DVL called ``n``, once, with every key
named after it, so that the first DVL (``n = "DVL"``: ``estimate_DVL_sf``,
``std_Dv_DVL_sf_x`` ..., the blocks ``DVL_sf``, ``DVL_misalign``, ``DVL_lever``) and a further
one (``DVL2``: ``estimate_DVL2_sf``, ``std_Dv_DVL2_sf_x`` ..., ``DVL2_sf`` ...) are the same
definition:

* ``<n>_sf``: ``v_m = diag(1 + sf) R_SB v_EB_B + ...``; 3 components, or 1 common to the axes
  with ``<n>_sf_components = 1``; simulated as a random constant per axis from
  ``<n>_sim.ini``'s ``std_Dv_<n>_sf_*`` plus ``<n>_sf_known_*``;
* ``<n>_misalign``: the rotation vector ``e`` of the DVL axes relative to B,
  ``R_SB = exp([e]x)^T``; simulated from ``std_<n>_misalign_deg_*`` plus
  ``<n>_misalign_known_deg_*``;
* ``<n>_lever``: the lever arm ``l`` [m, B] from the IMU to the DVL that preproc did not
  compensate (the model predicts ``diag(1 + sf) R_SB (v_EB_B + omg_EB_B x l)``).

All three are random constants by default (``T_* = inf``) and off (``estimate_<n>_sf``,
``estimate_<n>_misalignment``, ``estimate_<n>_lever_arm`` = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

from navlab.core.config.base import Section, key_fields
from navlab.sensors.base import DEG, BiasFigures, StateBlock

__all__ = ["CalibrationBlocks", "calibration_blocks", "calib_lin_file"]


@dataclass(frozen=True)
class CalibrationBlocks:
    """The calibration blocks of one DVL (:func:`calibration_blocks`): ``sf``, ``misalign`` and
    ``lever`` (StateBlock each) and the DVL's simulator keys of known errors (``known``: the
    ``<n>_sf_known_*`` and ``<n>_misalign_known_deg_*`` key fields)."""

    sf: StateBlock
    misalign: StateBlock
    lever: StateBlock
    known: tuple

    @property
    def groups(self) -> tuple[str, str, str]:
        """The three block names, in the order the DVL model's offsets take them."""
        return (self.sf.group, self.misalign.group, self.lever.group)

    @property
    def all(self) -> tuple[StateBlock, StateBlock, StateBlock]:
        return (self.sf, self.misalign, self.lever)


def calib_lin_file(name: str) -> str:
    """The velocities file of navlab-calib's second pass for the DVL ``name``
    (``<name>_calib_velocity.txt``)."""
    return f"{name}_calib_velocity.txt"


def calibration_blocks(name: str, figures: tuple[int, int, int, int, int, int]
                       ) -> CalibrationBlocks:
    """The scale-factor, misalignment and lever-arm blocks of the DVL ``name`` (module
    docstring).

    Parameters
    ----------
    name : str
        The DVL's name (``DVL``, ``DVL2``): every key and block is named after it.
    figures : tuple of 6 int
        Figure numbers: scale factor estimate and its error, misalignment estimate and its
        error, lever arm estimate and its error.

    Returns
    -------
    CalibrationBlocks
    """
    n = name
    f = figures
    cs = Section(f"{n} scale factor and misalignment states (navlab extension, off by default)")
    vs = Section(f"{n} scale factor error (Dv_{n}_sf)")
    vx = Section("navlab extensions (optional): random constant error, misalignment")
    vk = Section(f"navlab extensions (optional): known {n} calibration errors (added to the "
                 "draws)")
    sf = StateBlock(
        f"{n}_sf", f"Dv_{n}_sf", ("x", "y", "z"), ("x", "y", "z"), "-", "ppm", 1e6,
        tuple(f"std_Dv_{n}_sf_{a}" for a in "xyz"), tuple(f"T_Dv_{n}_sf_{a}" for a in "xyz"),
        BiasFigures(f[0], f[1], None, None), sim_tv=f"{n}_tv", title=f"{n} scale factor",
        kind="calibration", switch=f"estimate_{n}_sf", reader=n, dim_key=f"{n}_sf_components",
        est_keys=key_fields(**{
            f"estimate_{n}_sf": cs.key("-", f"estimate the {n} scale-factor error (1) or not "
                                       "(0)", "flag01", default=0, ext=True),
            f"{n}_sf_components": cs.key("-", f"{n} scale-factor states: 3 (one per axis) or 1 "
                                         "(common to the axes)", "count", default=3, ext=True),
            **{f"std_Dv_{n}_sf_{a}": cs.key("-", f"scale factor error std, {a} (1 component: "
                                            "x)", "std", default=5e-3, ext=True)
               for a in "xyz"},
            **{f"T_Dv_{n}_sf_{a}": cs.key("s", f"scale factor time constant, {a} (inf: random "
                                          "constant)", "T", default=float("inf"), ext=True)
               for a in "xyz"},
            f"{n}_calib_lin_from_file": cs.key(
                "-", f"linearise the {n} scale-factor and misalignment columns at the "
                f"velocities of {calib_lin_file(n)} (1; navlab-calib's second pass) or at the "
                "prior estimate (0)", "flag01", default=0, ext=True)}),
        sim_file=n,
        sim_keys=key_fields(**{
            f"std_Dv_{n}_sf_{a}": vs.key("-", f"scale factor error std, {a}", "std",
                                         ex=100e-6) for a in "xyz"}),
        sim_const_keys=tuple(f"std_Dv_{n}_sf_{a}" for a in "xyz"))
    misalign = StateBlock(
        f"{n}_misalign", f"{n}_misalign", ("x", "y", "z"), ("x", "y", "z"), "rad", "deg",
        1.0 / DEG, tuple(f"std_{n}_misalign_deg_{a}" for a in "xyz"),
        tuple(f"T_{n}_misalign_{a}" for a in "xyz"), BiasFigures(f[2], f[3], None, None),
        ini_scale=DEG, sim_tv=f"{n}_tv", title=f"{n} misalignment", kind="calibration",
        switch=f"estimate_{n}_misalignment", reader=n,
        est_keys=key_fields(**{
            f"estimate_{n}_misalignment": cs.key("-", f"estimate the {n} mounting misalignment "
                                                 "(1) or not (0)", "flag01", default=0,
                                                 ext=True),
            **{f"std_{n}_misalign_deg_{a}": cs.key("deg", f"mounting misalignment std about {a}",
                                                   "std", default=1.0, ext=True)
               for a in "xyz"},
            **{f"T_{n}_misalign_{a}": cs.key("s", f"misalignment time constant about {a} (inf: "
                                             "random constant)", "T", default=float("inf"),
                                             ext=True) for a in "xyz"}}),
        sim_file=n,
        sim_keys=key_fields(**{
            f"std_{n}_misalign_deg_{a}": vx.key("deg", f"mounting misalignment std about {a}",
                                                "std", default=0.0, ext=True) for a in "xyz"}),
        sim_const_keys=tuple(f"std_{n}_misalign_deg_{a}" for a in "xyz"), sim_scale=DEG)
    lever = StateBlock(
        f"{n}_lever", f"{n}_lever", ("x", "y", "z"), ("x", "y", "z"), "m", "m", 1.0,
        tuple(f"std_{n}_lever_arm_{a}" for a in "xyz"),
        tuple(f"T_{n}_lever_arm_{a}" for a in "xyz"), BiasFigures(f[4], f[5], None, None),
        sim_tv=f"{n}_tv", title=f"{n} lever arm", kind="calibration",
        switch=f"estimate_{n}_lever_arm", reader=n,
        est_keys=key_fields(**{
            f"estimate_{n}_lever_arm": cs.key("-", f"estimate the {n} lever arm left after "
                                              "preproc (1) or not (0)", "flag01", default=0,
                                              ext=True),
            **{f"std_{n}_lever_arm_{a}": cs.key("m", f"lever arm std, {a} (in B)", "std",
                                                default=1.0, ext=True) for a in "xyz"},
            **{f"T_{n}_lever_arm_{a}": cs.key("s", f"lever arm time constant, {a} (inf: random "
                                              "constant)", "T", default=float("inf"), ext=True)
               for a in "xyz"}}))
    known = key_fields(
        **{f"{n}_sf_known_{a}": vk.key("-", f"scale factor error added to the draw, {a}",
                                       default=0.0, ext=True) for a in "xyz"},
        **{f"{n}_misalign_known_deg_{a}": vk.key("deg", f"misalignment rotation vector added "
                                                 f"to the draw, about {a}", default=0.0,
                                                 ext=True) for a in "xyz"})
    return CalibrationBlocks(sf, misalign, lever, known)
