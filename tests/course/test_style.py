import matplotlib as mpl
import matplotlib.colors as mcolors
import matplotlib.pyplot as plt

from nerffeat_lite.course.style import PALETTE, legend_outside, use_series_style


def test_the_palette_is_okabe_ito_and_becomes_the_line_cycle():
    assert PALETTE["blue"] == "#0072B2" and PALETTE["vermillion"] == "#D55E00"
    assert all(mcolors.is_color_like(colour) for colour in PALETTE.values())
    with mpl.rc_context():
        use_series_style()
        cycle = [c["color"] for c in mpl.rcParams["axes.prop_cycle"]]
        assert cycle == list(PALETTE.values())
        assert mpl.rcParams["figure.constrained_layout.use"]


def test_the_legend_sits_right_of_the_axes():
    with mpl.rc_context():
        use_series_style()
        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, 1], label="line")
        legend_outside(ax)
        fig.canvas.draw()
        box = ax.get_legend().get_window_extent()
        assert box.x0 > ax.get_window_extent().x1 and box.width > 0
        plt.close(fig)
