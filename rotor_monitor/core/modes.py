"""Modes of the piecewise-smooth (Filippov) rotor/stator system and the event kinds."""

from enum import IntEnum


class Mode(IntEnum):
    """
    Which smooth vector field drives the state.

    FREE is free flight (R < R0), integrated in Cartesian coordinates so that the centre
    R = 0 is regular; the contact modes use the polar form, where R ≥ R0 > 0.
    """

    FREE = 0      #: no contact, R < R0 (Cartesian state X, Y, X', Y', θ)
    SLIP_POS = 1  #: contact, V_rel > 0, vector field F1 (region S1)
    SLIP_NEG = 2  #: contact, V_rel < 0, vector field F2 (region S2)
    STICK = 3     #: contact, on the sliding set Σs (pure rolling), Utkin's flow Fs


class EventKind(IntEnum):
    """Kinds of located switching events."""

    CONTACT = 0     #: R reaches R0 from inside
    SEPARATION = 1  #: R falls to R0 from outside
    CROSSING = 2    #: V_rel changes sign through the crossing set Σc
    STICK = 3       #: the orbit reaches Σ on Σs and starts to roll (V_rel = 0)
    SLIP = 4        #: the orbit leaves Σs at ∂Σs (L_F1 H = 0 or L_F2 H = 0)


CONTACT_MODES = (Mode.SLIP_POS, Mode.SLIP_NEG, Mode.STICK)
