"""Property-based: a bag damaged anywhere (cut, flipped, overwritten, inserted bytes) scans and reads
as far as it is whole, or raises BagError naming it; nothing else escapes (issue 39)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from neuroloop_nodes.recording.bag import BagError
from neuroloop_nodes.recording.reader import BagReader
from tests.sources.test_reader_mutations import SETTINGS, mutate, mutations

from .test_bag import write_bag


@SETTINGS
@given(data=st.data())
def test_a_damaged_bag_scans_or_is_a_bag_error(tmp_path_factory, tmp_path, typestore, definitions, data):
    src = tmp_path_factory.getbasetemp() / "mutation_source"
    if not src.exists():
        w, _ = write_bag(src, typestore, definitions, n=10, chunk_size=1024)
        w.close()
    raw = next(src.glob("*.mcap")).read_bytes()
    d = tmp_path / "bag"
    d.mkdir(exist_ok=True)
    (d / "bag_0.mcap").write_bytes(mutate(raw, data.draw(mutations(len(raw)))))
    try:
        r = BagReader(d)
        r.scan()
        for _ in r.messages():
            pass
    except BagError as exc:
        assert "bag" in str(exc)
