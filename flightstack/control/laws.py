"""The inner-loop laws, in one place: their codes (what a compiled step compares), their names in
a controller file, and what follows from the law (whether the SMC/SMDO part runs, which core and
which true perturbation belong to it).

- NDI-SMC/SMDO: Eq. (10) on the NDI core (Eq. 4), perturbation ``eps_ndi`` (Eq. 7);
- INDI-SMC/SMDO: Eq. (19) on the INDI core (Eq. 13), perturbation ``eps_indi`` (Eq. 17);
- INDI: the INDI core alone (no SMC, no SMDO), perturbation ``eps_indi``.
"""
from __future__ import annotations

from enum import IntEnum

__all__ = ["Law", "LAW_NAMES", "LAW_CODES", "LAW_NDI_SMC", "LAW_INDI_SMC", "LAW_INDI", "law_of"]


class Law(IntEnum):
    """An inner-loop law; the value is the code ``ControllerParams.law`` holds (and the MAVLink
    parameter CTRL_TYPE carries)."""

    NDI_SMC = 0
    INDI_SMC = 1
    INDI = 2

    @property
    def file_name(self) -> str:
        """The law's name in a controller file (``controller.type``)."""
        return LAW_NAMES[self]

    @property
    def smc(self) -> bool:
        """True if the law has the SMC/SMDO part (Eqs. 3, 5-8 / 14-18)."""
        return self is not Law.INDI

    @property
    def core(self) -> str:
        """'ndi' (Eq. 4) or 'indi' (Eq. 13)."""
        return "ndi" if self is Law.NDI_SMC else "indi"

    @property
    def perturbation(self) -> str:
        """The name of the law's true perturbation: 'eps_ndi' (Eq. 7) or 'eps_indi' (Eq. 17)."""
        return f"eps_{self.core}"

    @property
    def label(self) -> str:
        """The paper's name of the law."""
        return {Law.NDI_SMC: "NDI-SMC/SMDO", Law.INDI_SMC: "INDI-SMC/SMDO", Law.INDI: "INDI"}[self]


#: law -> its name in a controller file, in the order of the schema's choices
LAW_NAMES = {Law.INDI_SMC: "indi-smc", Law.NDI_SMC: "ndi-smc", Law.INDI: "indi"}
#: controller-file name -> code
LAW_CODES = {name: int(law) for law, name in LAW_NAMES.items()}
# the codes as plain integers, for compiled code
LAW_NDI_SMC, LAW_INDI_SMC, LAW_INDI = int(Law.NDI_SMC), int(Law.INDI_SMC), int(Law.INDI)


def law_of(value) -> Law:
    """The law of a controller-file name ('indi-smc'), a code (1), a :class:`Law`, a validated
    controller file (dict) or a flight's metadata (dict with ``controller``)."""
    if isinstance(value, dict):
        value = value["controller"]["type"] if isinstance(value.get("controller"), dict) else value["controller"]
    if isinstance(value, str):
        return Law(LAW_CODES[value])
    return Law(int(value))
