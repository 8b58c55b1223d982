"""Helpers shared by the CLI tests."""


def one_line(main, argv, capsys, *needles, rc=2):
    """Run ``main(argv)``: it returns ``rc`` and prints one ``taichi-seg: error:`` line holding every needle."""
    assert main(argv) == rc
    err = capsys.readouterr().err
    assert err.startswith("taichi-seg: error:") and len(err.strip().splitlines()) == 1, err
    for n in needles:
        assert n in err, (n, err)
    return err
