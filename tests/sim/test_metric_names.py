"""Metric titles say what they measure, never a spec name alone (issue 23.9)."""


def test_metric_titles_never_name_a_spec_alone():
    # Issue 23.9: a world metric's title says what it counts; "freezing" or "blocking"
    # alone would read as the spec a certificate covers.
    from xain_verify.sim import metrics
    from xain_verify.sim.warehouse import IN_FRONT_M
    from xain_verify.tables import _tables

    columns = [*metrics.COLUMNS, *metrics.TABLE_I, *metrics.COLUMNS_NARROW]
    columns += [*_tables.TABLE_II, *_tables.TABLE_III, *_tables._STAGE_COLUMNS]
    for _, title, _ in columns:
        bare = title.lower().replace("the paper's freezing", "").replace("paper's freezing", "")
        assert "freez" not in bare and "blocking" not in bare, title
    assert f"{IN_FRONT_M:.2f} m in front" in _tables.TABLE_III[0][1]
