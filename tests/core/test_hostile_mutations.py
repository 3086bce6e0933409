"""A short seeded mutation run in the regular suite (``make fuzz`` runs a longer, coverage-guided
one): a few thousand mutants of valid model and parameter files (``mutate.py``), read in one
fresh process limited to 1 GiB. Each must load or give ModelFormatError, none may take more
than 10 s, and the run must stay under 400 MB."""

from hostile_child import Server

SEED = 20261215
COUNT = 3000


def test_mutants_load_or_give_model_format_error(tmp_path):
    server = Server()
    try:
        out = server.ask(mutate=SEED, count=COUNT, dir=str(tmp_path))
    finally:
        server.close()
    assert "failures" in out, out  # the process died or was killed
    print(f"{COUNT} mutants (seed {SEED}): {out['loaded']} loaded, {out['reasons']} kinds of "
          f"refusal, slowest {out['slowest']:.3f} s, peak {out['peak_mb']:.0f} MB")
    assert out["failures"] == []
    assert out["slowest"] < 10 and out["peak_mb"] < 400
    # the mutants reach past the first checks: some still load, the refusals are varied
    assert 0 < out["loaded"] < COUNT and out["reasons"] >= 50
