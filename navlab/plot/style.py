"""Graph colours and line styles of the plot menu (guide Figure 2.1 note, 4.2, C.2.1.1, C.2.1.3).

The guide fixes three colours: **blue** is the measurement, **red** the smoothed estimate, **green**
the real-time Kalman filter.  The rest are navlab's choice and are shown on the colour figure
(menu button 7, figure 48):

======================  ==========  =========================================================
role                    colour      used for
======================  ==========  =========================================================
``meas``                blue        sensor measurements (``_m``)
``smooth``              red         smoothed estimates (``_smooth``)
``KF``                  green       real-time Kalman filter estimates (``_KF_u``)
``true``                black       truth from the simulator
``naveq``               magenta     navigation equations (``_naveq_c``)
``std_KF``              green --    KF standard deviation (+-1 sigma, +-3 sigma dotted)
``std_smooth``          red --      smoother standard deviation
``model``               green       QC: +-1 and +-3 sigma of the KF sensor model
``meas_minus_est``      red :       QC: measurement minus estimate
``innov``               blue        innovations (measurement minus prediction)
``innov_std``           cyan --     +-1 sigma of the predicted innovation
``rejected``            orange x    measurements the innovation gate rejected
======================  ==========  =========================================================
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LineStyle:
    """A matplotlib line style: colour, line style, width and marker."""

    color: str
    linestyle: str = "-"
    linewidth: float = 1.0
    marker: str = ""
    label: str = ""

    def kwargs(self) -> dict:
        """Keyword arguments for ``Axes.plot``."""
        return {"color": self.color, "linestyle": self.linestyle, "linewidth": self.linewidth,
                "marker": self.marker or "None"}


STYLES: dict[str, LineStyle] = {
    "meas": LineStyle("tab:blue", "-", 0.8, label="measurement"),
    "smooth": LineStyle("red", "-", 1.2, label="smoothed"),
    "KF": LineStyle("green", "-", 1.0, label="real-time KF"),
    "true": LineStyle("black", "-", 1.0, label="true (simulator)"),
    "naveq": LineStyle("magenta", "-", 1.0, label="navigation equations"),
    "std_KF": LineStyle("green", "--", 0.8, label="KF std"),
    "std_smooth": LineStyle("red", "--", 0.8, label="smoother std"),
    "model": LineStyle("green", "-", 0.8, label="KF model"),
    "bias_est": LineStyle("red", "-", 2.5, label="bias estimate (QC)"),
    "meas_minus_est": LineStyle("red", ":", 0.8, label="measurement minus estimate"),
    "innov": LineStyle("tab:blue", "-", 0.8, label="innovation"),
    "innov_std": LineStyle("cyan", "--", 0.8, label="innovation std"),
    "rejected": LineStyle("darkorange", "None", 1.0, marker="x",
                          label="rejected by the innovation gate"),
}

#: colour of a bias std that exceeds 3 times the model in the numerical summary (guide 4.2.1)
ALARM_COLOR = "red"

#: width of the on-screen figures, inches
FIG_SIZE = (10.0, 7.5)

#: at most this many points per drawn line (min/max decimation keeps the envelope)
MAX_DRAWN_POINTS = 2500


def style(role: str) -> LineStyle:
    """The line style of a role (``meas``, ``smooth``, ``KF``, ...); KeyError for unknown roles."""
    return STYLES[role]
