# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Every ``xdrr`` subcommand checks its numbers and paths before any work: a bad invocation, run in-process
(``xdrr_ros.cli.main``), exits with status 2 and ONE line on stderr, ``xdrr <cmd>: argument --x: why``,
naming the argument, and writes nothing. A good invocation still works."""
from __future__ import annotations

import pytest

from xdrr_ros.cli import COMMANDS, main

# (argv with {tmp} = an empty folder, {file} = a regular file in it, {missing} = a path that does not exist,
#  the argument the message must name)
BAD = [
    ("simulate --cobb 200 --out {tmp}/sim", "--cobb"),
    ("simulate --cobb nan --out {tmp}/sim", "--cobb"),
    ("simulate --seed -1 --out {tmp}/sim", "--seed"),
    ("simulate --size 10 --out {tmp}/sim", "--size"),
    ("simulate --apex T13 --out {tmp}/sim", "--apex"),
    ("simulate --half-span 0 --out {tmp}/sim", "--half-span"),
    ("simulate --jitter-deg -1 --out {tmp}/sim", "--jitter-deg"),
    ("simulate --scatter 1.5 --out {tmp}/sim", "--scatter"),
    ("simulate --photons -5 --out {tmp}/sim", "--photons"),
    ("simulate --patch-size 0 --out {tmp}/sim", "--patch-size"),
    ("simulate --out {file}/sim", "--out"),
    ("simulate --out {file}", "--out"),
    ("bench render --sizes 0 --json {tmp}/r.json", "--sizes"),
    ("bench render --sizes 128,abc --json {tmp}/r.json", "--sizes"),
    ("bench render --backends vulkan --json {tmp}/r.json", "--backends"),
    ("bench render --seconds inf --json {tmp}/r.json", "--seconds"),
    ("bench render --threads 0 --json {tmp}/r.json", "--threads"),
    ("bench render --json {file}/r.json", "--json"),
    ("bench register --metric foo --json {tmp}/r.json", "--metric"),
    ("bench register --trials -1 --json {tmp}/r.json", "--trials"),
    ("bench register --level Q1 --json {tmp}/r.json", "--level"),
    ("bench register --popsizes 2 --json {tmp}/r.json", "--popsizes"),
    ("bench register --field-mm 0 --json {tmp}/r.json", "--field-mm"),
    ("bench sampler --populations 0 --json {tmp}/r.json", "--populations"),
    ("bench replay --rate 0 --json {tmp}/r.json", "--rate"),
    ("bench replay --messages 0 --json {tmp}/r.json", "--messages"),
    ("bench replay --json {tmp}", "--json"),
    ("bench phantom --size 99999 --json {tmp}/r.json", "--size"),
    ("bench phantom --repeats 0 --json {tmp}/r.json", "--repeats"),
    ("bench translator --view ap --json {tmp}/t.json", "--view"),
    ("bench translator --repeats 0 --json {tmp}/t.json", "--repeats"),
    ("bench translator --json {file}/t.json", "--json"),
    ("bench hostile --mesh-faces 0 --json {tmp}/h.json", "--mesh-faces"),
    ("bench hostile --json {file}/h.json", "--json"),
    ("bench markers --faces 0", "--faces"),
    ("bench markers --json {file}/m.json", "--json"),
    ("evaluate separation --trials 0 --json {tmp}/t.json", "--trials"),
    ("evaluate separation --levels T1,Q1 --json {tmp}/t.json", "--levels"),
    ("evaluate separation --metrics NCC,FOO --json {tmp}/t.json", "--metrics"),
    ("evaluate separation --popsize 1 --json {tmp}/t.json", "--popsize"),
    ("evaluate separation --restarts 99 --json {tmp}/t.json", "--restarts"),
    ("evaluate separation --json {tmp}", "--json"),
    ("evaluate translator --variants 0 --json {tmp}/t.json", "--variants"),
    ("evaluate translator --json {file}/t.json", "--json"),
    ("evaluate translator --views pa,ap --json {tmp}/t.json", "--views"),
    ("evaluate translator --weights-dir {missing} --json {tmp}/t.json", "--weights-dir"),
    ("evaluate translator --validation --variants 3 --json {tmp}/t.json", "--validation"),
    ("evaluate target --validation --variants 3 --json {tmp}/t.json", "--validation"),
    ("evaluate pipeline --validation --variants 3 --json {tmp}/t.json", "--validation"),
    ("train translator --view pa --context-shift-mm -1 --out {tmp}/run", "--context-shift-mm"),
    ("evaluate target --metrics FOO --json {tmp}/t.json", "--metrics"),
    ("evaluate target --targets bar --json {tmp}/t.json", "--targets"),
    ("evaluate target --uncertainty -1 --json {tmp}/t.json", "--uncertainty"),
    ("evaluate target --levels Q1 --json {tmp}/t.json", "--levels"),
    ("evaluate pipeline --workers 0 --json {tmp}/t.json", "--workers"),
    ("evaluate pipeline --modes 0 --json {tmp}/t.json", "--modes"),
    ("evaluate update --modes 0 --json {tmp}/t.json", "--modes"),
    ("evaluate pipeline --weights-dir {missing} --json {tmp}/t.json", "--weights-dir"),
    ("evaluate pipeline --metric foo --json {tmp}/t.json", "--metric"),
    ("evaluate pipeline --detection-sd -1 --json {tmp}/t.json", "--detection-sd"),
    ("evaluate update --updates 0 --json {tmp}/t.json", "--updates"),
    ("evaluate update --workers 0 --json {tmp}/t.json", "--workers"),
    ("evaluate update --targets bar --json {tmp}/t.json", "--targets"),
    ("evaluate update --weights-dir {missing} --json {tmp}/t.json", "--weights-dir"),
    ("evaluate all --only foo --out {tmp}/r", "--only"),
    ("evaluate all --out {file}/r", "--out"),
    ("train translator --view pa --size 100 --out {tmp}/run", "--size"),
    ("train translator --view pa --batch 0 --out {tmp}/run", "--batch"),
    ("train translator --view pa --gan-weight -1 --out {tmp}/run", "--gan-weight"),
    ("train translator --view pa --ct {missing} --labels {missing}", "--ct"),
    ("train translator --view pa --ct {file} --out {tmp}/run", "--ct and --labels"),
    ("train translator --view pa --export {tmp}", "--export"),
    ("train translator --view xray", "--view"),
    ("demo --levels T1,Q3 --out {tmp}/demo", "--levels"),
    ("demo --cobb 200 --out {tmp}/demo", "--cobb"),
    ("demo --out {file}/demo", "--out"),
    ("session --rate 0 --out {tmp}/run", "--rate"),
    ("session --timeout 0 --out {tmp}/run", "--timeout"),
    ("session --bag {missing} --out {tmp}/run", "--bag"),
    ("session --out {file}/run", "--out"),
    ("record --output {file}", "--output"),
    ("record --compression xz --output {tmp}/bag", "--compression"),
    ("bag phantom --pairs 0 --out {tmp}/bag", "--pairs"),
    ("bag phantom --period 0 --out {tmp}/bag", "--period"),
    ("bag phantom --cobb 200 --out {tmp}/bag", "--cobb"),
    ("bag phantom --out {file}/bag", "--out"),
    ("bag phantom --seed 100 --out {tmp}/bag", "--seed"),     # a translator training variant
    ("bag phantom --seed 150 --out {tmp}/bag", "--seed"),     # reserved for training variants
    ("train translator --view pa --train-variants 101 --out {tmp}/run", "--train-variants"),
    ("train translator --view pa --crop-alignment diagonal --out {tmp}/run", "--crop-alignment"),
    ("evaluate failures --seed 1 --calibration-seed 1 --json {tmp}/f.json", "--calibration-seed"),
    ("evaluate failures --levels T4,Q1 --json {tmp}/f.json", "--levels"),
    ("evaluate failures --max-false-ok 0.9 --json {tmp}/f.json", "--max-false-ok"),
    ("evaluate failures --mode elastic --json {tmp}/f.json", "--mode"),
    ("evaluate failures --mode nonrigid --workers 0 --json {tmp}/f.json", "--workers"),
    ("evaluate failures --from-cases {missing} --json {tmp}/f.json", "--from-cases"),
    ("evaluate failures --json {file}/f.json", "--json"),
    ("evaluate failures --write-calibration {file}/c.json --json {tmp}/f.json", "--write-calibration"),
    ("bag recover {missing}", "bag"),
    ("bag recover {tmp} --output {file}", "--output"),
    ("bench recorder-kill --runs 0", "--runs"),
    ("bench load --rate 0", "--rate"),
    ("bench load --bag {missing}", "--bag"),
    ("bench load --json {file}/l.json", "--json"),
    ("bench recorder-kill --json {file}/k.json", "--json"),
    ("bench two-hosts --runs 0", "--runs"),
    ("bench two-hosts --bag {missing}", "--bag"),
    ("record --chunk-size 1 --output {tmp}/bag", "--chunk-size"),
    ("replay {missing}", "bag"),
    ("replay {tmp} --rate 0", "--rate"),
    ("replay {tmp} --delay -1", "--delay"),
    ("replay {tmp} --start-offset -5", "--start-offset"),
]


def _argv(template, tmp_path):
    (tmp_path / "a_file").write_text("x")
    paths = {"tmp": tmp_path, "file": tmp_path / "a_file", "missing": tmp_path / "missing"}
    return [w.format(**paths) for w in template.split()]


@pytest.mark.parametrize("template,argument", BAD, ids=[t for t, _ in BAD])
def test_bad_invocation_one_line_status_2_nothing_written(tmp_path, capsys, template, argument):
    argv = _argv(template, tmp_path)
    before = sorted(tmp_path.rglob("*"))
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    words = [w for w in argv if not w.startswith("-")][:2]
    command = " ".join(words if tuple(words) in COMMANDS else words[:1])
    assert e.value.code == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith(f"xdrr {command}: ") and argument in err, err
    assert "Traceback" not in err
    assert sorted(tmp_path.rglob("*")) == before                 # nothing written


def test_every_command_is_in_the_table():
    tried = {tuple(w for w in t.split()[:2] if not w.startswith(("-", "{"))) for t, _ in BAD}
    tried = {w if w in COMMANDS else w[:1] for w in tried}
    assert set(COMMANDS) == tried


def test_good_invocation_still_works(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["bench", "replay", "--messages", "5", "--period", "0.02", "--json", str(out)]) == 0
    assert out.exists() and '"received": 5' in out.read_text()


def test_failure_calibration_variants_are_not_the_reports_or_the_test_variants():
    import argparse

    from xdrr_ros.evaluation.failure_detection_cli import add_arguments
    from xdrr_ros.translation.dataset import evaluation_seeds

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--json", "f.json"])
    calibration = set(evaluation_seeds(args.calibration_seed, args.variants))
    assert not calibration & set(evaluation_seeds(args.seed, args.variants))    # its own test variants
    assert not calibration & set(evaluation_seeds(1, 3))                         # the README's figures (--seed 1)
