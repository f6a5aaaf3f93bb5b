"""The posterior report renders every section and image, and fails loudly on bad samplers."""

from __future__ import annotations

import base64
import html
from html.parser import HTMLParser

import numpy as np
import pytest
import xarray as xr

from bayes_intent.bayes import _arviz, dp_mixture
from bayes_intent.bayes.predictive import ModelData, attach_model_data
from bayes_intent.exceptions import ConvergenceWarning
from bayes_intent.hmm import GaussianHMM
from bayes_intent.reports import (
    SECTIONS,
    PosteriorFileError,
    default_ci_prob,
    load_posterior,
    posterior_report,
    sampler_name,
    save_posterior,
)

PI = np.array([1.0, 0.0, 0.0])
A = np.array([[0.9, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]])
MU = np.array([[0.0, 0.0], [3.0, 1.0], [6.0, -1.0]])
VAR = np.ones((3, 2))


class _Parse(HTMLParser):
    def __init__(self):
        super().__init__()
        self.sections, self.images, self.verdict = [], [], []
        self._in_verdict = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self.sections.append(a["id"])
        if tag == "img":
            self.images.append((self.sections[-1], a["src"]))
        if tag == "p" and "verdict" in a.get("class", ""):
            self._in_verdict = True

    def handle_data(self, data):
        if self._in_verdict:
            self.verdict.append(data.strip())
            self._in_verdict = False


def _hmm_idata(chains=4, draws=100, diverging=0, shift=0.0, seed=0):
    truth = GaussianHMM.from_params(PI, A, means=MU, covars=VAR)
    X = np.concatenate([truth.sample(50, random_state=i)[0] for i in range(3)])
    rng = np.random.default_rng(seed)
    shape = (chains, draws)
    tm = np.zeros((*shape, 3, 3))
    tm[..., 0, :2] = rng.dirichlet([90, 10], size=shape)
    tm[..., 1, 1:] = rng.dirichlet([90, 10], size=shape)
    tm[..., 2, 2] = 1.0
    mu = MU + 0.1 * rng.standard_normal((*shape, 3, 2))
    mu[0] += shift
    div = np.zeros(shape, dtype=bool)
    div.flat[:diverging] = True
    tree = _arviz.to_datatree(
        {
            "posterior": {
                "startprob": np.broadcast_to(PI, (*shape, 3)).copy(),
                "transmat": tm,
                "means": mu,
                "covars": np.broadcast_to(VAR, (*shape, 3, 2)).copy(),
            },
            "sample_stats": {"diverging": div, "energy": rng.normal(size=shape)},
        },
        dims={
            "startprob": ["state"],
            "transmat": ["state", "state_to"],
            "means": ["state", "feature"],
        },
    )
    lend = np.array([-np.inf, -np.inf, 0.0])
    return attach_model_data(
        tree, ModelData(X, np.array([0, 50, 100, 150]), lend, "gaussian", "diag")
    )


def _check_rendered(rep):
    p = _Parse()
    p.feed(rep.html.read_text(encoding="utf-8"))
    assert tuple(p.sections) == SECTIONS
    assert p.images, "no figures embedded"
    for _, src in p.images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    for path in rep.figures.values():
        assert path.parent == rep.html.parent and path.read_bytes()[:4] == b"\x89PNG"
    assert len(rep.figures) == len(p.images)
    return p


def test_hmm_report_renders_every_section_and_passes(tmp_path):
    rep = posterior_report(_hmm_idata(draws=250), tmp_path / "out", ess_min=100, n_draws=40)
    p = _check_rendered(rep)
    assert rep.passed and p.verdict == ["PASS"]
    assert rep.html.name == "report.html"
    with_img = {s for s, _ in p.images}
    assert {"trace", "rank", "sampler", "transitions", "segmentation", "ppc"} <= with_img
    text = rep.html.read_text(encoding="utf-8")
    assert "elpd LOO" in text and "means[2,1]" in text


def test_report_fails_loudly_on_divergences_and_high_rhat(tmp_path):
    bad = _hmm_idata(diverging=5, shift=1.5)
    with pytest.warns(ConvergenceWarning, match="failed its gates"):
        rep = posterior_report(bad, tmp_path / "bad.html", ess_min=100, n_draws=20)
    p = _check_rendered(rep)
    assert not rep.passed and p.verdict == ["FAIL"]
    text = rep.html.read_text(encoding="utf-8")
    assert "5 divergent transitions" in text and "R-hat" in rep.reasons[0]
    assert rep.figures["trace"].name == "bad_trace.png"


def test_report_from_netcdf_file_and_model_comparison(tmp_path):
    nc = tmp_path / "post.nc"
    _hmm_idata().to_netcdf(nc)
    other = _hmm_idata(seed=1)
    rep = posterior_report(
        nc, tmp_path, ess_min=100, rhat_max=1.05, n_draws=20, compare={"K=3 again": other}
    )
    _check_rendered(rep)
    assert rep.passed
    text = rep.html.read_text(encoding="utf-8")
    assert "K=3 again" in text and "log_likelihood" in other.children


def test_dp_report_shows_cluster_count(tmp_path):
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(m, 0.3, size=(30, 2)) for m in (0.0, 4.0)])
    idata = dp_mixture(X, draws=150, tune=50, chains=2, random_state=1)
    rep = posterior_report(idata, tmp_path, ess_min=10, rhat_max=1.1)
    p = _check_rendered(rep)
    assert "count_n_occupied" in rep.figures and ("n_states" in {s for s, _ in p.images})
    assert "not an HMM" in rep.html.read_text(encoding="utf-8")


def test_report_errors(tmp_path):
    with pytest.raises(TypeError, match="`idata` must be an xarray.DataTree"):
        posterior_report(42, tmp_path)
    with pytest.raises(ValueError, match="does not exist"):
        posterior_report(tmp_path / "missing.nc", tmp_path)
    with pytest.raises(ValueError, match="`var_names` must name posterior variables"):
        posterior_report(_hmm_idata(draws=10), tmp_path, var_names=["nope"])


# ---------------------------------------------------------------- sampler name, interval width
def _page_meta(rep):
    text = rep.html.read_text(encoding="utf-8")
    return text.split("</h1><p>", 1)[1].split("</p>", 1)[0]


def _without_sampler(idata):
    for attrs in (idata.attrs, idata["posterior"].attrs):
        attrs.pop("sampler", None)
        attrs.pop("inference_library", None)
    return idata


@pytest.mark.parametrize(
    ("where", "key", "value", "shown"),
    [
        ("posterior", "sampler", "nutpie", "nutpie"),  # what sample_posterior records
        ("posterior", "inference_library", "pymc", "pymc"),  # what pm.sample records
        ("root", "sampler", "gibbs", "gibbs"),
        (None, None, None, "unknown"),
    ],
)
def test_sampler_name_reads_what_samplers_record(tmp_path, where, key, value, shown):
    idata = _without_sampler(_hmm_idata(draws=10))
    if where == "posterior":
        idata["posterior"].attrs[key] = value
    elif where == "root":
        idata.attrs[key] = value
    assert sampler_name(idata) == shown
    nc = tmp_path / "post.nc"  # netCDF keeps group and root attributes
    save_posterior(idata, nc)
    assert sampler_name(load_posterior(nc)) == shown


def _diag_row(text, label):
    """Header and the row of ``label`` of the diagnostics table, as strings."""
    table = text.split('<section id="diagnostics">', 1)[1].split("</table>", 1)[0]
    header = [h.split("</th>")[0] for h in table.split("<th>")[1:]]
    for row in table.split("<tr>")[2:]:
        cells = [c.split("</td>")[0] for c in row.split("<td>")[1:]]
        if cells and cells[0] == label:
            return header, cells
    raise AssertionError(f"no row {label!r}")


def test_report_of_a_nutpie_file_names_it_and_uses_arviz_default_intervals(tmp_path):
    import arviz as az

    idata = _without_sampler(_hmm_idata(draws=200))
    idata["posterior"].attrs["sampler"] = "nutpie"  # as sample_posterior leaves it
    nc = tmp_path / "post.nc"
    save_posterior(idata, nc)
    rep = posterior_report(nc, tmp_path / "r.html", ess_min=10, rhat_max=1.2, n_draws=10)
    text = html.unescape(rep.html.read_text(encoding="utf-8"))
    assert _page_meta(rep).endswith("sampler: nutpie")
    assert default_ci_prob() == az.rcParams["stats.ci_prob"] == 0.89
    header, cells = _diag_row(text, "means[1,0]")
    assert header[3:5] == ["5.5%", "94.5%"]
    # the peer: ArviZ's own summary of the same draws (equal-tailed, its default width);
    # the table shows 3 significant digits
    row = az.summary(idata, var_names=["means"]).loc["means[1, 0]"]
    assert float(cells[3]) == pytest.approx(float(row["eti89_lb"]), rel=2e-3)
    assert float(cells[4]) == pytest.approx(float(row["eti89_ub"]), rel=2e-3)
    assert "Intervals: 89% equal-tailed" in text and "ArviZ's default" in text
    assert "with 89% equal-tailed intervals" in text
    assert "94%" not in text


def test_report_states_a_requested_interval_width(tmp_path):
    idata = _hmm_idata(draws=200)
    rep = posterior_report(
        idata, tmp_path / "r.html", ess_min=10, rhat_max=1.2, n_draws=10, ci_prob=0.5
    )
    text = html.unescape(rep.html.read_text(encoding="utf-8"))
    header, cells = _diag_row(text, "means[1,0]")
    draws = np.asarray(idata["posterior"]["means"].values)[..., 1, 0].ravel()
    assert header[3:5] == ["25%", "75%"]
    assert float(cells[3]) == pytest.approx(np.quantile(draws, 0.25), rel=2e-3)
    assert "Intervals: 50% equal-tailed" in text and "as asked (ArviZ's default is 89%)" in text


def test_report_refuses_an_interval_width_outside_0_1(tmp_path):
    with pytest.raises(ValueError, match=r"`ci_prob` must be a probability in \(0, 1\); got 1.5"):
        posterior_report(_hmm_idata(draws=20), tmp_path, ci_prob=1.5)


def test_saved_posterior_with_missing_strings_loads_back(tmp_path):
    # nutpie records divergence_message as None for draws that did not diverge; netCDF
    # reads those back as "", which must not break the file's checksum
    messages = np.array([[None, "divergence at step 3"]], dtype=object)
    tree = xr.DataTree.from_dict({
        "posterior": xr.Dataset({"x": (("chain", "draw"), np.ones((1, 2)))}),
        "sample_stats": xr.Dataset({"divergence_message": (("chain", "draw"), messages)}),
    })  # fmt: skip
    save_posterior(tree, tmp_path / "post.nc")
    back = load_posterior(tmp_path / "post.nc")
    assert back["sample_stats"]["divergence_message"].values.tolist() == [
        ["", "divergence at step 3"]
    ]
    # a value changed inside the file is still refused
    back["sample_stats"]["divergence_message"].values[0, 1] = "edited"
    back.to_netcdf(tmp_path / "edited.nc", engine="h5netcdf")
    with pytest.raises(PosteriorFileError, match="does not match its checksum"):
        load_posterior(tmp_path / "edited.nc")
