"""compare.load_run: one phi.csv or taps.csv as a DataFrame with the contract's columns."""

import numpy as np
import pandas as pd
import pytest

import compare
from acquisition import PHI_COLUMNS, TAPS_COLUMNS, InputError


def _phi_table():
    rows = {c: [None, None] for c in PHI_COLUMNS}
    rows.update(tap=[1, 2], image=["a.png", "b.png"], gamma=[4.0, 4.1], nu=[25.0, 25.0],
                phi=[0.8, None], status=["ok", "error"], run=["r", "r"])
    return pd.DataFrame(rows)


def test_a_phi_table_keeps_every_row_with_the_contract_first(tmp_path):
    table = _phi_table()
    # Written with an extra column first and the contract's shuffled.
    shuffled = table[list(reversed(PHI_COLUMNS))].assign(extra=[1, 2])[
        ["extra", *reversed(PHI_COLUMNS)]]
    shuffled.to_csv(tmp_path / "phi.csv", index=False)
    df = compare.load_run(tmp_path)
    assert list(df.columns) == [*PHI_COLUMNS, "extra"]
    assert df.tap.tolist() == [1, 2] and df.phi.iloc[0] == 0.8 and np.isnan(df.phi.iloc[1])
    assert compare.load_run(tmp_path / "phi.csv").equals(df)


def test_a_taps_table_and_bad_input(tmp_path):
    taps = pd.DataFrame({c: [1.0, 2.0] for c in TAPS_COLUMNS}).assign(settled=["True", "False"])
    taps.to_csv(tmp_path / "taps.csv", index=False)
    df = compare.load_run(tmp_path)
    assert list(df.columns) == list(TAPS_COLUMNS) and df.settled.tolist() == [True, False]
    taps.drop(columns="phi").to_csv(tmp_path / "taps.csv", index=False)
    with pytest.raises(InputError, match="'phi'"):
        compare.load_run(tmp_path)
    with pytest.raises(InputError, match="phi.csv"):
        compare.load_run(tmp_path / "nothing")
