def test_every_choice_has_plain_words_and_round_trips():
    """Issue 12: the designer lists a choice as its value and plain words ("interp: targets
    interpolated …"), and reads the value back from that text."""
    from mmlib.design import PARAMS

    for spec in PARAMS:
        if not spec.choices:
            continue
        assert len(spec.words) == len(spec.choices), spec.name
        for c in spec.choices:
            text = spec.choice_text(c)
            assert text.startswith(f"{c}: ") and len(text) > len(c) + 8
            assert spec.choice_value(text) == c and spec.choice_value(c) == c
