"""UFF dataset 58 reader (beltid.io.uff): files written with pyuff itself, ASCII and binary."""

import numpy as np
import pyuff
import pytest

from beltid.errors import InputError
from beltid.io import read_frf
from beltid.io.types import FRF
from beltid.io.uff import read_uff, write_uff

F = np.linspace(1.0, 300.0, 400)
W = 2 * np.pi * F
H_REC = 1.0 / ((2 * np.pi * 62.5) ** 2 - W**2 + 1j * 0.01 * (2 * np.pi * 62.5) ** 2)


def dset58(data, *, binary=0, func_type=4, num=8, den=13, units="NONE", id1="NONE",
           id4="NONE", rsp_node=1, rsp_dir=3, rsp_ent_name="NONE", x=F, spacing=0):
    return pyuff.prepare_58(
        binary=binary, id1=id1, id2="NONE", id3="NONE", id4=id4, id5="NONE",
        func_type=func_type, rsp_node=rsp_node, rsp_dir=rsp_dir, ref_node=1, ref_dir=3,
        rsp_ent_name=rsp_ent_name, ref_ent_name="NONE", abscissa_spacing=spacing,
        abscissa_spec_data_type=18, ordinate_spec_data_type=num, orddenom_spec_data_type=den,
        ordinate_axis_units_lab=units, data=data, x=x)


def write(path, sets):
    uff = pyuff.UFF(str(path))
    for s in sets:  # 'add' only: pyuff's 'overwrite' loses a binary set's header
        uff.write_sets(s, mode="add")
    return str(path)


@pytest.mark.parametrize("binary", [0, 1], ids=["ascii", "binary"])
def test_round_trip_kinds_ids_and_coherence(tmp_path, binary):
    coh = np.linspace(0.2, 1.0, F.size)
    path = write(tmp_path / "campaign.uff", [
        dset58(H_REC, binary=binary, id1="Span FRF tension_N=396 sensor=quarter"),
        dset58(coh, binary=binary, func_type=6, num=0, den=0, id1="coherence"),
        dset58(1j * W * H_REC, binary=binary, num=11, id1="belt span, 198 N", rsp_node=2,
               rsp_ent_name="sixth"),
        dset58(-(W**2) * H_REC, binary=binary, num=12, id4="tension 495 N", rsp_node=3),
    ])
    frfs = read_uff(path)
    assert [f.kind for f in frfs] == ["receptance", "mobility", "accelerance"]
    assert [f.tension_N for f in frfs] == [396.0, 198.0, 495.0]
    assert [f.sensor for f in frfs] == ["quarter", "sixth", "node3+Z"]
    tol = 1e-10  # ordinates are double precision in both forms
    np.testing.assert_allclose(frfs[0].H, H_REC, rtol=tol)
    np.testing.assert_allclose(frfs[1].H, 1j * W * H_REC, rtol=tol)
    # abscissae: binary exact, ASCII E13.5 (6 significant digits)
    np.testing.assert_allclose(frfs[0].frequency_Hz, F, rtol=0 if binary else 5e-6)
    np.testing.assert_allclose(frfs[0].coherence, coh, rtol=1e-10)
    assert frfs[1].coherence is None
    assert all(f.source == path and f.provenance["sha256"] for f in frfs)


def test_even_spacing_units_and_inverse_frf(tmp_path):
    path = write(tmp_path / "units.unv", [
        dset58(1e3 * H_REC, units="mm/N", spacing=1, x=np.arange(400) * 0.5 + 1.0),
        dset58(-(W**2) * H_REC / 9.80665, num=0, den=0, units="g/N"),
        dset58(1.0 / H_REC, num=13, den=8),  # dynamic stiffness (N/m)
    ])
    a, b, c = read_uff(path)
    assert a.kind == "receptance"
    np.testing.assert_allclose(a.H, H_REC, rtol=1e-10)
    np.testing.assert_allclose(a.frequency_Hz, np.arange(400) * 0.5 + 1.0, rtol=1e-5)
    assert b.kind == "accelerance"
    np.testing.assert_allclose(b.H, -(W**2) * H_REC, rtol=1e-10)
    assert c.kind == "receptance"
    np.testing.assert_allclose(c.H, H_REC, rtol=1e-10)


def test_unknown_ordinate_warns_and_kind_argument(tmp_path):
    path = write(tmp_path / "plain.uff", [dset58(H_REC, num=0, den=0)])
    with pytest.warns(UserWarning, match="read as receptance"):
        (frf,) = read_uff(path)
    assert frf.kind == "receptance"
    (frf,) = read_uff(path, kind="mobility")
    assert frf.kind == "mobility"


def test_write_uff_round_trip_and_read_frf_dispatch(tmp_path):
    frfs = [FRF(F, H_REC, tension_N=297.0, sensor="quarter", coherence=np.full(F.size, 0.9)),
            FRF(F, 1j * W * H_REC, kind="mobility", tension_N=297.0, sensor="sixth")]
    for binary in (False, True):
        p = tmp_path / f"out{int(binary)}.uff"
        write_uff(p, frfs, binary=binary)
        write_uff(p, frfs, binary=binary)  # overwrite, not append
        back = read_frf(str(p))
        assert len(back) == 2
        for a, b in zip(back, frfs):
            assert (a.kind, a.tension_N, a.sensor) == (b.kind, b.tension_N, b.sensor)
            np.testing.assert_allclose(a.H, b.H, rtol=1e-10)
        assert back[0].coherence is not None and back[1].coherence is None


def test_not_a_uff_file(tmp_path):
    p = tmp_path / "notes.uff"
    p.write_text("this is not a universal file\n")
    with pytest.raises(InputError, match=r"notes.uff.*not a Universal File"):
        read_uff(p)
    with pytest.raises(InputError, match=r"missing.uff.*does not exist"):
        read_uff(tmp_path / "missing.uff")
    b = tmp_path / "noise.uff"
    b.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(InputError, match="noise.uff"):
        read_uff(b)


def test_uff_without_dataset_58_or_without_frf(tmp_path):
    nodes = pyuff.prepare_15(node_nums=[1, 2], def_cs=[0, 0], disp_cs=[0, 0], color=[1, 1],
                             x=[0.0, 1.0], y=[0.0, 0.0], z=[0.0, 0.0])
    p = write(tmp_path / "geometry.uff", [nodes])
    with pytest.raises(InputError, match=r"geometry.uff.*no dataset 58.*15"):
        read_uff(p)
    t = np.linspace(0, 1, 50)
    q = write(tmp_path / "time.uff", [dset58(np.sin(t), func_type=1, num=8, den=0, x=t)])
    with pytest.raises(InputError, match=r"time.uff.*no FRF.*function types found: 1"):
        read_uff(q)


def test_real_ordinate_frf_is_an_error(tmp_path):
    p = write(tmp_path / "real.uff", [dset58(np.abs(H_REC))])
    with pytest.raises(InputError, match=r"real.uff.*dataset 58 number 1.*real"):
        read_uff(p)
