"""The static-SASS reader of ``benchmarks/sass_stage.py``: which instructions it counts as the owner stage."""

import pytest
from paths import benchmark_module

SASS = """
        /*0100*/                   LDS.64 R2, [R4] ;
        /*0110*/                   BAR.SYNC.DEFER_BLOCKING 0x0 ;
        /*0120*/                   DFMA R2, R4, R6, R2 ;
        /*0130*/              @!P0 BRA 0x160 ;
        /*0140*/                   SHFL.BFLY PT, R8, R2, 0x4, 0x1f ;
        /*0150*/                   DADD R2, R2, R8 ;
        /*0160*/               @P1 STS.64 [R4], R2 ;
        /*0170*/                   BAR.SYNC.DEFER_BLOCKING 0x0 ;
        /*0180*/                   SHFL.BFLY PT, R8, R2, 0x2, 0x1f ;
        /*0190*/                   BAR.SYNC.DEFER_BLOCKING 0x0 ;
"""


def test_the_stage_is_what_lies_between_the_barriers_around_the_first_butterfly():
    mod = benchmark_module("sass_stage")
    stage = mod.stage_instructions(SASS)
    assert len(stage) == 5
    assert stage[0].startswith("DFMA") and stage[-1].startswith("@P1 STS.64")
    assert mod.opcode_counts(stage) == {"DFMA": 1, "BRA": 1, "SHFL": 1, "DADD": 1, "STS": 1}


def test_a_build_without_a_butterfly_or_barriers_is_refused():
    mod = benchmark_module("sass_stage")
    with pytest.raises(SystemExit, match="no SHFL.BFLY"):
        mod.stage_instructions(SASS.replace("SHFL.BFLY", "SHFL.IDX"))
    with pytest.raises(SystemExit, match="between two block barriers"):
        mod.stage_instructions(SASS.replace("BAR.SYNC", "NOP"))
