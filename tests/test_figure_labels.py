"""Every reproduce figure names the thesis figure it stands for, checked against the thesis's
list of figures (jaxctrl/thesis/thesis_figures.json)."""

import pytest

from jaxctrl.thesis import reproduce
from jaxctrl.thesis.figures import EXTRA, figure_numbers, thesis_figures

FIGURES = thesis_figures()


def test_the_list_of_figures_is_complete():
    per_chapter = {c: sum(k.startswith(f"{c}.") for k in FIGURES) for c in "12345"}
    assert per_chapter == {"1": 3, "2": 15, "3": 15, "4": 53, "5": 51}
    assert FIGURES["3.15"].startswith("Side-by-side anova1 plots")


def test_labels_parse():
    assert figure_numbers("Fig 2.15") == ["2.15"]
    assert figure_numbers("Figs 4.48-4.50") == ["4.48", "4.49", "4.50"]
    assert figure_numbers(EXTRA) == [] and figure_numbers(f"{EXTRA}: PIDSMCB") == []
    for bad in ("box plots", "Figs 4.5-5.2", "Figs 4.9-4.5", "MSE"):
        with pytest.raises(ValueError, match="figure label"):
            figure_numbers(bad)


def test_every_item_figure_names_existing_thesis_figures():
    labelled = 0
    for item in reproduce.ITEMS:
        for label in item.figure_labels:
            for number in figure_numbers(label):
                assert number in FIGURES, (item.id, label, number)
            labelled += 1
    assert labelled >= 20


# what each figure of a comparison draws, and the words its thesis figures' captions carry
_KINDS = (("tracking", "control"), ("mse",), ("box plot",))


@pytest.mark.parametrize("item", [i for i in reproduce.ITEMS if i.id.startswith("compare.")],
                         ids=lambda i: i.id)
def test_a_comparisons_figures_match_the_thesis_captions(item):
    for label, words in zip(item.figure_labels, _KINDS):
        for number in figure_numbers(label):
            caption = FIGURES[number].lower()
            assert any(w in caption for w in words), (item.id, label, number, caption)


def test_the_anova_figure_sets_jaxctrl_beside_the_printed_table(tmp_path):
    from jaxctrl.thesis import figures
    from jaxctrl.thesis.items import _anova_panels

    rows = [dict(kind="comparison", table="3.4.6", level=lv, J_pso=1e-5 * lv, J_NN=2e-5,
                 J_ANFIS=3e-5) for lv in (1.75, 2.85, 7.55)] + [dict(kind="training")]
    panels = _anova_panels(rows)
    assert panels["jaxctrl, Table 3.4.6"]["PSO"] == pytest.approx([1.75e-5, 2.85e-5, 7.55e-5])
    printed = panels["printed, Table 3.5.5"]
    assert printed["NN"][0] == 7.91e-05 and printed["ANFIS"][-1] == 8.08e-06
    assert all(len(v) == 5 for v in printed.values())
    figures.anova_boxes(panels, tmp_path / "anova.png")
    assert (tmp_path / "anova.png").stat().st_size > 5_000
