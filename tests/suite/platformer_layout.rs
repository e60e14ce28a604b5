//! The platformer's Rust structs and constants against `shaders/platformer/types.wgsl`.

use gpucur::env::platformer::{self as pf, Enemy, PlatParams, PlatState, TYPES_WGSL};

#[test]
fn plat_structs_match_types_wgsl() {
    crate::assert_layout!(
        PlatParams,
        TYPES_WGSL,
        "PlatParams",
        [
            num_envs,
            seed,
            action_repeat,
            timeout_tics,
            level_w,
            flag_px,
            num_spawns,
            spawn_offset,
            start_x,
            start_y,
            reward_mode,
            no_reward,
            living_penalty,
            summary_cap,
            pad0,
            pad1
        ]
    );
    crate::assert_layout!(
        Enemy,
        TYPES_WGSL,
        "Enemy",
        [x, y, vx, vy, kind, mode, timer, on_ground]
    );
    crate::assert_layout!(
        PlatState,
        TYPES_WGSL,
        "PlatState",
        [
            x, y, vx, vy, on_ground, jumping, a_prev, facing, cam_x, max_x, next_spawn, tic,
            episode, length, ep_return, skid, enemies
        ]
    );
    // A 16-byte multiple, so that it could also be bound as a uniform.
    assert_eq!(std::mem::size_of::<PlatParams>() % 16, 0);
}

#[test]
fn every_wgsl_constant_equals_its_rust_twin() {
    let rust: Vec<(&str, i64)> = vec![
        ("SUB_BITS", pf::SUB_BITS as i64),
        ("SUB_ONE", pf::SUB_ONE as i64),
        ("MAX_WALK", pf::MAX_WALK as i64),
        ("MAX_RUN", pf::MAX_RUN as i64),
        ("ACC_WALK", pf::ACC_WALK as i64),
        ("ACC_RUN", pf::ACC_RUN as i64),
        ("DEC_RELEASE", pf::DEC_RELEASE as i64),
        ("DEC_SKID", pf::DEC_SKID as i64),
        ("AIR_BRAKE", pf::AIR_BRAKE as i64),
        ("RUN_JUMP_SPEED", pf::RUN_JUMP_SPEED as i64),
        ("JUMP_V_WALK", pf::JUMP_V_WALK as i64),
        ("JUMP_V_RUN", pf::JUMP_V_RUN as i64),
        ("G_HELD", pf::G_HELD as i64),
        ("G_FALL", pf::G_FALL as i64),
        ("MAX_FALL", pf::MAX_FALL as i64),
        ("STOMP_V", pf::STOMP_V as i64),
        ("ENEMY_SPEED", pf::ENEMY_SPEED as i64),
        ("MARIO_BOX_X", pf::MARIO_BOX_X as i64),
        ("MARIO_BOX_W", pf::MARIO_BOX_W as i64),
        ("MARIO_SIDE_Y", pf::MARIO_SIDE_Y as i64),
        ("MARIO_FALL_SIDE_Y", pf::MARIO_FALL_SIDE_Y as i64),
        ("ENEMY_BOX_X", pf::ENEMY_BOX_X as i64),
        ("ENEMY_BOX_W", pf::ENEMY_BOX_W as i64),
        ("ENEMY_BOX_Y", pf::ENEMY_BOX_Y as i64),
        ("STOMP_DEPTH", pf::STOMP_DEPTH as i64),
        ("SCREEN_W", pf::SCREEN_W as i64),
        ("SCREEN_H", pf::SCREEN_H as i64),
        ("CAM_PUSH", pf::CAM_PUSH as i64),
        ("SPAWN_AHEAD", pf::SPAWN_AHEAD as i64),
        ("MAP_ROWS", pf::MAP_ROWS as i64),
        ("MAX_ENEMIES", pf::MAX_ENEMIES as i64),
        ("KIND_GOOMBA", pf::KIND_GOOMBA as i64),
        ("KIND_KOOPA", pf::KIND_KOOPA as i64),
        ("MODE_EMPTY", pf::MODE_EMPTY as i64),
        ("MODE_WALK", pf::MODE_WALK as i64),
        ("MODE_SQUASHED", pf::MODE_SQUASHED as i64),
        ("WAKE_MAX", pf::WAKE_MAX as i64),
        ("SQUASH_TICS", pf::SQUASH_TICS as i64),
        ("BTN_RIGHT", pf::BTN_RIGHT as i64),
        ("BTN_LEFT", pf::BTN_LEFT as i64),
        ("BTN_DOWN", pf::BTN_DOWN as i64),
        ("BTN_UP", pf::BTN_UP as i64),
        ("BTN_A", pf::BTN_A as i64),
        ("BTN_B", pf::BTN_B as i64),
        ("NUM_ACTIONS", pf::NUM_ACTIONS as i64),
        ("CAUSE_NONE", pf::CAUSE_NONE as i64),
        ("CAUSE_PIT", pf::CAUSE_PIT as i64),
        ("CAUSE_GOOMBA", pf::CAUSE_GOOMBA as i64),
        ("CAUSE_KOOPA", pf::CAUSE_KOOPA as i64),
        ("EVENT_FLAG", pf::EVENT_FLAG as i64),
        ("REWARD_NONE", pf::REWARD_NONE as i64),
        ("REWARD_DISTANCE", pf::REWARD_DISTANCE as i64),
        ("TILE_SOLID_FROM", pf::TILE_SOLID_FROM as i64),
        ("SPR_MARIO_STAND", pf::SPR_MARIO_STAND as i64),
        ("SPR_MARIO_WALK1", pf::SPR_MARIO_WALK1 as i64),
        ("SPR_MARIO_JUMP", pf::SPR_MARIO_JUMP as i64),
        ("SPR_MARIO_SKID", pf::SPR_MARIO_SKID as i64),
        ("SPR_GOOMBA", pf::SPR_GOOMBA as i64),
        ("SPR_GOOMBA_FLAT", pf::SPR_GOOMBA_FLAT as i64),
        ("SPR_KOOPA1", pf::SPR_KOOPA1 as i64),
        ("SPR_KOOPA_SHELL", pf::SPR_KOOPA_SHELL as i64),
        ("FRAME", pf::FRAME as i64),
        ("STACK", pf::STACK as i64),
        ("FRAME_WORDS", pf::FRAME_WORDS as i64),
        ("OBS_WORDS", pf::OBS_WORDS as i64),
        ("PAIRS", pf::PAIRS as i64),
        ("PAIR_WORDS", pf::PAIR_WORDS as i64),
        ("CROP_X", pf::CROP_X as i64),
        ("CROP_Y", pf::CROP_Y as i64),
        ("COEF_ONE", pf::COEF_ONE as i64),
        ("GFX_PALETTE", pf::GFX_PALETTE as i64),
        ("GFX_TAPS_X", pf::GFX_TAPS_X as i64),
        ("GFX_TAPS_Y", pf::GFX_TAPS_Y as i64),
        ("GFX_INV_X", pf::GFX_INV_X as i64),
        ("GFX_SPRITES", pf::GFX_SPRITES as i64),
        ("GFX_QUADS", pf::GFX_QUADS as i64),
    ];
    let module = naga::front::wgsl::parse_str(TYPES_WGSL)
        .unwrap_or_else(|e| panic!("{}", e.emit_to_string(TYPES_WGSL)));
    let mut wgsl = Vec::new();
    for (_, c) in module.constants.iter() {
        let name = c.name.clone().expect("named constant");
        let v = match module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::I32(v)) => v as i64,
            naga::Expression::Literal(naga::Literal::U32(v)) => v as i64,
            naga::Expression::Literal(naga::Literal::AbstractInt(v)) => v,
            ref other => panic!("constant {name}: not an integer literal: {other:?}"),
        };
        wgsl.push((name, v));
    }
    for (name, v) in &wgsl {
        let r = rust
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("WGSL constant {name} has no Rust twin in this test"));
        assert_eq!(r.1, *v, "{name}: Rust {} vs WGSL {v}", r.1);
    }
    assert_eq!(
        wgsl.len(),
        rust.len(),
        "every Rust twin listed here exists in types.wgsl"
    );
}

#[test]
fn gfx_offsets_fit_their_tables() {
    use pf::gfx;
    assert!(gfx::GFX_TAPS_X + 42 <= gfx::GFX_TAPS_Y);
    assert!(gfx::GFX_TAPS_Y + 42 <= gfx::GFX_INV_X);
    assert!(gfx::GFX_INV_X + 257 <= gfx::GFX_SPRITES);
    assert_eq!(gfx::GFX_QUADS, gfx::GFX_SPRITES + gfx::sprite::COUNT * 64);
    assert_eq!(pf::TILE_SOLID_FROM as u8, pf::level::tile::SOLID_FROM);
}
