//! Level files: the built-in levels' facts, and every malformed-file error with its
//! `file:line:col: what` message. Config errors of the platformer.

use std::path::Path;

use gpucur::env::platformer::level::{self, Palette};
use gpucur::env::{EnvConfig, EnvKind, make_env};
use gpucur::gpu::Backend;

/// A valid 20-wide level: header on lines 1-3, `---` on line 4, map rows on lines 5..=19.
fn rows() -> Vec<String> {
    let mut r = vec![".".repeat(20); 15];
    r[12] = "..M.........g....F..".into();
    r[11] = ".................F..".into();
    r[13] = "#".repeat(20);
    r[14] = "#".repeat(20);
    r
}

fn text(rows: &[String]) -> String {
    format!(
        "name: t\npalette: day\ntime: 300\n---\n{}\n",
        rows.join("\n")
    )
}

fn err(text: &str) -> String {
    match level::parse(text, Path::new("bad.txt")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn set(rows: &mut [String], line: usize, col: usize, c: char) {
    // line: 1-based file line of a map row (5..=19), col: 1-based.
    let r = &mut rows[line - 5];
    r.replace_range(col - 1..col, &c.to_string());
}

#[test]
fn the_valid_base_level_parses() {
    let l = level::parse(&text(&rows()), Path::new("ok.txt")).unwrap();
    assert_eq!(
        (l.width, l.start, l.flag_col, l.time),
        (20, (2, 12), 17, 300)
    );
    assert_eq!(l.palette, Palette::Day);
    assert_eq!(l.spawns.len(), 1);
    assert_eq!(l.timer_tics(), 300 * 24);
}

#[test]
fn builtin_levels_have_the_documented_facts() {
    let l1 = level::load("1").unwrap();
    assert_eq!(l1.palette, Palette::Day);
    assert_eq!((l1.start.0 * 16 + 8) as i32, 40, "Mario starts at x 40");
    let dist = l1.flag_px() - 40;
    assert!(
        (3100..3300).contains(&dist),
        "level 1's flag is ≈3,200 units from the start: {dist}"
    );
    let l2 = level::load("2").unwrap();
    assert_eq!(l2.palette, Palette::Night);
    assert!(
        l2.spawns.len() > l1.spawns.len(),
        "level 2 has more enemies"
    );
    let l3 = level::load("3").unwrap();
    assert_eq!(l3.palette, Palette::Day);
    let koopas = |l: &level::Level| {
        l.spawns
            .iter()
            .filter(|s| s.kind == level::KIND_KOOPA)
            .count()
    };
    assert!(
        koopas(&l3) > koopas(&l1),
        "level 3 has the second enemy kind"
    );
    // Pipes of 2 to 4 tiles in level 1.
    let mut heights = std::collections::BTreeSet::new();
    for x in 0..l1.width as i32 {
        if l1.tile(x, 12) == level::tile::PIPE_L {
            heights.insert(
                (0..13)
                    .rev()
                    .take_while(|&y| l1.tile(x, y) >= level::tile::PIPE_TOP_L)
                    .count(),
            );
        }
    }
    assert_eq!(heights.into_iter().collect::<Vec<_>>(), vec![2, 3, 4]);
}

#[test]
fn malformed_levels_name_the_place_and_the_problem() {
    let base = rows();
    let mut cases: Vec<(String, &str)> = Vec::new();
    let mut r = base.clone();
    set(&mut r, 9, 7, 'Z');
    cases.push((
        text(&r),
        "bad.txt:9:7: unknown tile 'Z' (known: . # B ? X P = c b t C D F M g k)",
    ));
    let mut r = base.clone();
    r[3].push_str("..");
    cases.push((
        text(&r),
        "bad.txt:8:21: ragged map: this row has 22 tiles, the first row (line 5) has 20",
    ));
    let mut r = base.clone();
    r[6].truncate(10);
    cases.push((
        text(&r),
        "bad.txt:11:11: ragged map: this row has 10 tiles, the first row (line 5) has 20",
    ));
    cases.push((
        text(&base[..14]),
        "bad.txt:18:1: the map has 14 rows after `---` (line 4), a level needs exactly 15",
    ));
    cases.push((
        text(&base) + "....\n",
        "bad.txt:20:1: text after the 15 map rows (a level has exactly 15 rows)",
    ));
    let mut r = base.clone();
    set(&mut r, 17, 3, '.');
    cases.push((text(&r), "bad.txt:5:1: no Mario start 'M' in the map"));
    let mut r = base.clone();
    set(&mut r, 17, 9, 'M');
    cases.push((
        text(&r),
        "bad.txt:17:9: a second Mario start 'M' (the first is at 17:3)",
    ));
    let mut r = base.clone();
    set(&mut r, 16, 18, '.');
    set(&mut r, 17, 18, '.');
    cases.push((text(&r), "bad.txt:5:1: no flag 'F' in the map"));
    let mut r = base.clone();
    set(&mut r, 6, 16, 'F');
    cases.push((text(&r), "bad.txt:16:18: a second flag pole piece apart from the pole at 6:16 (a level has one pole, one column of contiguous 'F')"));
    let mut r = base.clone();
    set(&mut r, 18, 18, '.');
    set(&mut r, 19, 18, '.');
    cases.push((
        text(&r),
        "bad.txt:17:18: the flag pole must stand on a solid tile (# B ? X P =)",
    ));
    let mut r = base.clone();
    set(&mut r, 16, 18, '.');
    set(&mut r, 17, 18, '.');
    set(&mut r, 17, 2, 'F');
    set(&mut r, 17, 3, '.');
    set(&mut r, 17, 5, 'M');
    cases.push((
        text(&r),
        "bad.txt:17:2: the flag pole must be at least 2 tiles right of Mario's start",
    ));
    let mut r = base.clone();
    for c in 7..=9 {
        set(&mut r, 17, c, 'P');
    }
    cases.push((
        text(&r),
        "bad.txt:17:7: a pipe is 3 tiles wide here; pipes are 2 tiles wide",
    ));
    let narrow: Vec<String> = base.iter().map(|s| s[..15].to_string()).collect();
    let mut narrow = narrow;
    narrow[12] = "..M.........gF.".into();
    narrow[11] = ".............F.".into();
    cases.push((
        text(&narrow),
        "bad.txt:5:1: the map is 15 tiles wide, at least 16 (one screen) are needed",
    ));
    let mut r = base.clone();
    set(&mut r, 19, 3, 'M');
    set(&mut r, 17, 3, '.');
    cases.push((
        text(&r),
        "bad.txt:19:3: Mario's start cannot be on the bottom row",
    ));
    let body = text(&base);
    cases.push((
        body.replace("palette: day", "colour: day"),
        "bad.txt:2:1: unknown header \"colour\" (known: name, palette, time)",
    ));
    cases.push((
        body.replace("palette: day", "palette: dusk"),
        "bad.txt:2:10: unknown palette \"dusk\" (known: day, night)",
    ));
    cases.push((
        body.replace("time: 300", "time: soon"),
        "bad.txt:3:7: time \"soon\" is not a whole number of timer units",
    ));
    cases.push((
        body.replace("time: 300", "time: 0"),
        "bad.txt:3:7: time 0 is out of range (1..=9999 timer units of 24 tics)",
    ));
    cases.push((
        body.replace("time: 300", "time: 300\nname: again"),
        "bad.txt:4:1: duplicate header `name`",
    ));
    cases.push((body.replace("---\n", ""), "bad.txt:4:1: expected a header line `key: value` or `---` before the map, got \"....................\""));
    cases.push((
        "name: t\n; only a header\n".to_string(),
        "bad.txt:2:1: no `---` line: the map must follow the header after a line `---`",
    ));
    let wide: Vec<String> = base
        .iter()
        .map(|s| format!("{s}{}", &s[..2].repeat(503)))
        .collect();
    cases.push((
        text(&wide),
        "bad.txt:5:1025: the map is 1026 tiles wide, at most 1024 are allowed",
    ));
    // 40 wide, rows 1-11 full of goombas (11 a column, counted column by column): the 256th
    // is at column 24, row 3.
    let mut many: Vec<String> = vec![format!("{}.{}", "g".repeat(37), "g".repeat(2)); 11];
    many.push(format!("{:.<37}F..", ""));
    many.push(format!("..M{:.<34}F..", ""));
    many.push("#".repeat(40));
    many.push("#".repeat(40));
    cases.push((
        text(&many),
        "bad.txt:7:24: more than 255 enemies in one level",
    ));
    for (t, want) in cases {
        assert_eq!(err(&t), want);
    }
}

#[test]
fn level_files_load_from_paths_and_missing_ones_are_named() {
    let dir = std::env::temp_dir().join(format!("gpucur-plat-level-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("mine.txt");
    std::fs::write(&path, text(&rows())).unwrap();
    let l = level::load(path.to_str().unwrap()).unwrap();
    assert_eq!(l.name, "t");
    let e = level::load("no/such/level.txt").unwrap_err().to_string();
    assert_eq!(
        e,
        "invalid configuration: level \"no/such/level.txt\" is neither a built-in level (1, 2, 3) nor an existing file"
    );
    let e = level::load(dir.to_str().unwrap()).unwrap_err().to_string();
    assert!(e.starts_with(dir.to_str().unwrap()), "{e}");
}

#[test]
fn platformer_config_errors_are_clear() {
    let base = EnvConfig {
        kind: EnvKind::Platformer,
        ..EnvConfig::default()
    };
    let check = |c: EnvConfig, want: &str| match make_env(&c, &Backend::Cpu, 2) {
        Ok(_) => panic!("accepted {c:?}"),
        Err(e) => assert_eq!(e.to_string(), want),
    };
    check(
        EnvConfig {
            reward: "coins".into(),
            ..base.clone()
        },
        "invalid configuration: unknown platformer reward \"coins\" (known: none, distance)",
    );
    check(
        EnvConfig {
            noise: true,
            ..base.clone()
        },
        "invalid configuration: --noise is a maze setting; the platformer has no noise distractor",
    );
    check(
        EnvConfig {
            action_repeat: Some(0),
            ..base.clone()
        },
        "invalid configuration: action repeat must be at least 1",
    );
    check(
        EnvConfig {
            timeout_tics: Some(0),
            ..base.clone()
        },
        "invalid configuration: the time limit must be at least 1 tic",
    );
    check(
        EnvConfig {
            living_penalty: f32::NAN,
            ..base.clone()
        },
        "invalid configuration: living penalty NaN is not a finite number",
    );
    check(
        EnvConfig {
            level: "4".into(),
            ..base.clone()
        },
        "invalid configuration: level \"4\" is neither a built-in level (1, 2, 3) nor an existing file",
    );
    // Bad actions through the trait.
    let mut env = make_env(&base, &Backend::Cpu, 2).unwrap();
    assert_eq!(
        env.step(&[0]).unwrap_err().to_string(),
        "step: got 1 actions for 2 envs"
    );
    assert_eq!(
        env.step(&[0, 14]).unwrap_err().to_string(),
        "step: action 14 of env 1 is out of range (the platformer env has 14 actions)"
    );
    assert_eq!(
        env.final_observation(2).unwrap_err().to_string(),
        "final_observation: env 2 is out of range (2 envs)"
    );
}
