//! Vortex import and export: the fixtures in both layouts, bad input, the
//! all-or-nothing import, the export → import round trip, and a bounded
//! fuzz of both readers.

use excaval::storage::Storage;
use excaval::vortex::{self, Layout, VortexError, VortexSession};
use excaval::Rubric;
use proptest::prelude::*;

const WIDE: &str = include_str!("../data/vortex/wide.csv");
const LONG: &str = include_str!("../data/vortex/long.csv");

fn wide(text: &str) -> Result<vortex::ReadFile, VortexError> {
    vortex::read(text, "t.csv", Some(Layout::Wide))
}

fn long(text: &str) -> Result<vortex::ReadFile, VortexError> {
    vortex::read(text, "t.csv", Some(Layout::Long))
}

/// The error message of reading `text` in `layout`.
fn error_of(text: &str, layout: Layout) -> String {
    match vortex::read(text, "t.csv", Some(layout)) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn check_fixture_values(f: &vortex::ReadFile) {
    let ids: Vec<&str> = f.sessions.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, ["fx-a", "fx-b"]);
    let (a, b) = (&f.sessions[0], &f.sessions[1]);
    assert_eq!(a.times, [0.0, 1.0, 2.0, 3.0, 4.0]);
    assert_eq!(b.times, [0.0, 1.0, 2.0]);
    assert_eq!(a.last("Number of poles touched"), Some(2.0));
    assert_eq!(
        a.last("Number of tennis balls knocked over by operator"),
        Some(1.0)
    );
    assert_eq!(a.last("Engine Torque Average"), Some(29.5));
    assert_eq!(a.last("Fuel Consumption Rate Average"), Some(4.25));
    assert_eq!(a.last("Tracks Ground Pressure Front Left"), Some(50040.0));
    assert_eq!(b.last("Number of poles that fell over"), Some(1.0));
    assert_eq!(b.last("Engine Average Power"), Some(45.0));
    // The score column is the running total inside excaval.
    let score: Vec<f64> = (0..a.rows.len()).map(|i| a.metrics(i).score).collect();
    assert_eq!(score, [0.0, -2.0, -4.0, -6.0, -6.0]);
    assert_eq!(a.file_score, Some(-6.0));
    assert_eq!(b.file_score, Some(-10.0));
    let rubric = Rubric::arc_swipe();
    assert_eq!(a.assess(&rubric).total, -6.0);
    assert_eq!(b.assess(&rubric).total, -5.0);
}

#[test]
fn wide_fixture_reads_with_its_documented_values_and_warns_once() {
    let f = wide(WIDE).expect("reads");
    check_fixture_values(&f);
    assert_eq!(f.warnings.len(), 1, "{:?}", f.warnings);
    assert!(f.warnings[0].contains("Wind gust"));
    assert!(f.sessions[0].column("Wind gust").is_none());
}

#[test]
fn long_fixture_pivots_to_the_same_tables_as_the_wide_one() {
    let l = long(LONG).expect("reads");
    check_fixture_values(&l);
    assert_eq!(l.warnings.len(), 2, "{:?}", l.warnings);
    assert!(l.warnings.iter().any(|w| w.contains("Operator note")));
    assert!(l.warnings.iter().any(|w| w.contains("WIND_GUST")));
    let w = wide(WIDE).expect("reads");
    for (ls, ws) in l.sessions.iter().zip(&w.sessions) {
        assert_eq!(ls.times, ws.times);
        for (j, name) in ws.columns.iter().enumerate() {
            let lj = ls
                .column(name)
                .unwrap_or_else(|| panic!("long lacks {name}"));
            for i in 0..ws.rows.len() {
                assert_eq!(ls.rows[i][lj], ws.rows[i][j], "{} {name} row {i}", ws.id);
            }
        }
    }
    let header: Vec<_> = l.sessions[1]
        .header
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_str()))
        .collect();
    assert!(header.contains(&("Pass/Fail", "Fail")));
    assert_eq!(vortex::detect_layout(LONG), Layout::Long);
    assert_eq!(vortex::detect_layout(WIDE), Layout::Wide);
}

/// The wide fixture with one cell of line `line` (1-based, header = 1),
/// column `column` (by name) replaced.
fn wide_with(line: usize, column: &str, value: &str) -> String {
    let mut lines: Vec<String> = WIDE.lines().map(str::to_string).collect();
    let j = lines[0]
        .split(',')
        .position(|h| h == column)
        .expect("column");
    let mut cells: Vec<String> = lines[line - 1].split(',').map(str::to_string).collect();
    cells[j] = value.to_string();
    lines[line - 1] = cells.join(",");
    lines.join("\n") + "\n"
}

#[test]
fn wide_bad_input_names_file_line_and_column() {
    let col = |name: &str| {
        WIDE.lines()
            .next()
            .and_then(|h| h.split(',').position(|c| c == name))
            .map(|j| j + 1)
            .expect("column")
    };
    let torque = col("Engine Torque Average");
    for (value, why) in [
        ("fast", "\"fast\" is not a number"),
        ("NaN", "not a finite number"),
        ("inf", "not a finite number"),
        ("-infinity", "not a finite number"),
        ("", "empty cell"),
    ] {
        let e = error_of(&wide_with(4, "Engine Torque Average", value), Layout::Wide);
        assert!(
            e.starts_with(&format!(
                "t.csv:4:{torque}: column \"Engine Torque Average\""
            )),
            "{e}"
        );
        assert!(e.contains(why), "{value}: {e}");
    }
    let time = col("Time Step");
    let e = error_of(&wide_with(4, "Time Step", "1"), Layout::Wide);
    assert!(
        e.starts_with(&format!("t.csv:4:{time}:")) && e.contains("repeats"),
        "{e}"
    );
    let e = error_of(&wide_with(4, "Time Step", "0.5"), Layout::Wide);
    assert!(e.contains("goes back"), "{e}");
    let e = error_of(&wide_with(3, "Session id", " "), Layout::Wide);
    assert!(e.contains("empty session id"), "{e}");
}

#[test]
fn wide_structure_errors_are_clear() {
    // A missing required column is named.
    let dropped: String = WIDE
        .lines()
        .map(|l| {
            let mut c: Vec<&str> = l.split(',').collect();
            c.remove(3);
            c.join(",") + "\n"
        })
        .collect();
    assert_eq!(
        error_of(&dropped, Layout::Wide),
        "t.csv:1: missing required column \"Number of poles touched\""
    );
    // Header only: no sessions.
    let header = WIDE.lines().next().expect("header").to_string() + "\n";
    assert_eq!(
        error_of(&header, Layout::Wide),
        "t.csv:2:1: no sessions (a header and no rows)"
    );
    assert!(error_of("", Layout::Wide).contains("missing required column \"Session id\""));
    // A short row.
    let short = WIDE.replacen("fx-a,1,-2,", "fx-a,1,", 1);
    let e = error_of(&short, Layout::Wide);
    assert!(
        e.starts_with("t.csv:3:") && e.contains("fields where the header has"),
        "{e}"
    );
    // A duplicate header.
    let dup = WIDE.replacen("Wind gust", "Exercise Time", 1);
    assert!(error_of(&dup, Layout::Wide).contains("duplicate of column"));
    // An optional column empty for a whole session is not recorded there;
    // empty in one row only is an error.
    let pressure = WIDE
        .lines()
        .next()
        .and_then(|h| {
            h.split(',')
                .position(|c| c == "Tracks Ground Pressure Front Left")
        })
        .expect("column");
    let gaps: String = WIDE
        .lines()
        .map(|l| {
            let mut c: Vec<&str> = l.split(',').collect();
            if l.starts_with("fx-b") {
                c[pressure] = "";
            }
            c.join(",") + "\n"
        })
        .collect();
    let f = wide(&gaps).expect("reads");
    assert!(f.sessions[1]
        .column("Tracks Ground Pressure Front Left")
        .is_none());
    assert!(f.sessions[0]
        .column("Tracks Ground Pressure Front Left")
        .is_some());
    let e = error_of(
        &wide_with(8, "Tracks Ground Pressure Front Left", ""),
        Layout::Wide,
    );
    assert!(
        e.starts_with("t.csv:8:") && e.contains("empty cell in a column"),
        "{e}"
    );
}

#[test]
fn long_bad_input_names_file_line_and_column() {
    let lines: Vec<&str> = LONG.lines().collect();
    // Value not a number on line 5.
    let mut l = lines.clone();
    let bad = l[4].replacen(",0,0,,", ",0,oops,,", 1);
    l[4] = &bad;
    let e = error_of(&(l.join("\n") + "\n"), Layout::Long);
    assert!(
        e.starts_with("t.csv:5:9: column \"Value\": \"oops\""),
        "{e}"
    );
    // The same metric twice at one time step.
    let mut l = lines.clone();
    l.insert(3, lines[2]);
    let e = error_of(&(l.join("\n") + "\n"), Layout::Long);
    assert!(e.contains("two rows at time step 0"), "{e}");
    // Time going back within a session.
    let mut l = lines.clone();
    let last_a = l.iter().rposition(|r| r.starts_with("fx-a")).expect("rows");
    l.insert(last_a + 1, lines[2]);
    let e = error_of(&(l.join("\n") + "\n"), Layout::Long);
    assert!(e.contains("goes back"), "{e}");
    // A score that changes within a session.
    let changed = LONG.replacen("Pass,-6,", "Pass,-7,", 1);
    assert!(error_of(&changed, Layout::Long).contains("has score"));
    // Missing required column.
    let e = error_of(&LONG.replacen("Metric Name", "Metric", 1), Layout::Long);
    assert_eq!(e, "t.csv:1: missing required column \"Metric Name\"");
    // A session with rows of unknown metrics only is empty.
    let only_unknown = format!("{}\nfx-z,x,x,x,x,0,Nope.Metric,0,1,,\n", lines[0]);
    let e = error_of(&only_unknown, Layout::Long);
    assert!(
        e.starts_with("t.csv:2:7: session fx-z") && e.contains("no rows of a known metric"),
        "{e}"
    );
}

fn stored_counts(db: &Storage) -> (usize, usize) {
    let c = db.connect().expect("conn");
    let n = |sql: &str| c.query_row(sql, [], |r| r.get::<_, i64>(0)).expect("count") as usize;
    (
        n("SELECT COUNT(*) FROM sessions"),
        n("SELECT COUNT(*) FROM samples"),
    )
}

#[test]
fn an_import_stores_every_session_of_a_file_or_none() {
    let dir = tempfile::tempdir().expect("tmp");
    let db = Storage::open(&dir.path().join("x.db")).expect("db");
    let rubric = Rubric::arc_swipe();
    let f = wide(WIDE).expect("reads");
    let report = vortex::store_imported(&db, &f.sessions, "wide.csv", &rubric).expect("stored");
    assert_eq!(report.len(), 2);
    assert!(!report[0].disagrees());
    assert!(report[1].disagrees());
    assert_eq!(
        (report[1].file_score, report[1].recomputed),
        (Some(-10.0), -5.0)
    );
    assert_eq!(stored_counts(&db), (2, 8));
    // The one expert rule: fx-b is above −25 but stopped after 1 of the
    // file's 4 goals, so it is not an expert session; fx-a completed.
    let row = db.session("fx-b").expect("read").expect("there");
    assert_eq!(
        (row.source.as_str(), row.score, row.expert),
        ("imported", Some(-10.0), Some(false))
    );
    let row = db.session("fx-a").expect("read").expect("there");
    assert_eq!((row.score, row.expert), (Some(-6.0), Some(true)));
    // A second file whose second session is already stored: nothing of it
    // is stored, and what was stored stays.
    let mut again = wide(WIDE).expect("reads").sessions;
    again[0].id = "fx-new".into();
    let e = vortex::store_imported(&db, &again, "again.csv", &rubric).expect_err("duplicate");
    assert!(e.to_string().contains("fx-b is already stored"), "{e}");
    assert_eq!(stored_counts(&db), (2, 8));
    assert!(db.session("fx-new").expect("read").is_none());
}

#[test]
fn export_then_import_gives_identical_samples() {
    let dir = tempfile::tempdir().expect("tmp");
    let src = Storage::open(&dir.path().join("src.db")).expect("db");
    // Synthetic sessions (with noise and lapses) and imported ones with a
    // metric excaval does not simulate.
    let config = excaval::operators::population::PopulationConfig {
        operators: 3,
        sessions: 1,
        seed: 11,
        ..Default::default()
    };
    let pop = excaval::operators::population::run(&config, &|_, _| {}).expect("population");
    excaval::operators::population::store(&src, &pop, config.seed).expect("stored");
    let f = wide(WIDE).expect("reads");
    vortex::store_imported(&src, &f.sessions, "wide.csv", &Rubric::arc_swipe()).expect("stored");
    let ids = src.session_ids().expect("ids");
    assert_eq!(ids.len(), 5);
    let sessions: Vec<VortexSession> = ids
        .iter()
        .map(|id| {
            vortex::export_session(&src, id)
                .expect("read")
                .expect("there")
        })
        .collect();
    let text = vortex::write_wide(&sessions);
    let back = wide(&text).expect("reads back");
    assert!(back.warnings.is_empty(), "{:?}", back.warnings);
    let dst = Storage::open(&dir.path().join("dst.db")).expect("db");
    vortex::store_imported(&dst, &back.sessions, "export.csv", &Rubric::arc_swipe())
        .expect("stored");
    for id in &ids {
        let a = src.samples(id).expect("samples");
        let b = dst.samples(id).expect("samples");
        assert_eq!(a.len(), b.len(), "{id}");
        for ((_, ta, ma), (_, tb, mb)) in a.iter().zip(&b) {
            assert_eq!(ta.to_bits(), tb.to_bits(), "{id}");
            assert_eq!(ma, mb, "{id} at {ta}");
        }
        let (sa, sb) = (src.session(id).expect("r"), dst.session(id).expect("r"));
        assert_eq!(sa.map(|s| s.trainee_id), sb.map(|s| s.trainee_id));
    }
}

/// Mutations of a valid file: replace, insert or delete bytes, or cut it.
fn mutated(base: &'static str) -> impl Strategy<Value = String> {
    let len = base.len();
    prop::collection::vec((0..len, any::<u8>(), 0u8..4), 1..8).prop_map(move |edits| {
        let mut bytes = base.as_bytes().to_vec();
        for (at, b, op) in edits {
            let at = at.min(bytes.len().saturating_sub(1));
            match op {
                0 => bytes[at] = b,
                1 => bytes.insert(at, b),
                2 => {
                    bytes.remove(at);
                }
                _ => bytes.truncate(at),
            }
            if bytes.is_empty() {
                break;
            }
        }
        String::from_utf8_lossy(&bytes).into_owned()
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn the_wide_reader_never_panics(text in mutated(WIDE)) {
        let _ = wide(&text);
    }

    #[test]
    fn the_long_reader_never_panics(text in mutated(LONG)) {
        let _ = long(&text);
    }

    #[test]
    fn the_readers_never_panic_on_arbitrary_text(text in ".{0,400}") {
        let _ = wide(&text);
        let _ = long(&text);
    }
}

/// Regression (stored XSS): an import accepted any `Session id` and
/// `Trainee id` — markup, paths, quotes, megabyte ids — which the
/// instructor page then rendered.
#[test]
fn an_import_refuses_ids_outside_the_id_rule_and_stores_nothing() {
    let dir = tempfile::tempdir().expect("tmp");
    let db = Storage::open(&dir.path().join("x.db")).expect("db");
    let huge = "a".repeat(1_000_000);
    for bad in [
        "<img src=x onerror=alert(1)>",
        "../../etc/passwd",
        "quote\"d",
        huge.as_str(),
    ] {
        let e = error_of(&wide_with(2, "Session id", bad), Layout::Wide);
        assert!(
            e.starts_with("t.csv:2:1: column \"Session id\": session id must be"),
            "{e}"
        );
        assert!(e.len() < 300, "the message stays short");
    }
    // The trainee column of excaval's wide extension, on its own line.
    let with_trainee = WIDE
        .lines()
        .enumerate()
        .map(|(i, l)| match i {
            0 => format!("{l},Trainee id"),
            1 => format!("{l},<script>alert(1)</script>"),
            _ => format!("{l},ok-trainee"),
        })
        .collect::<Vec<_>>()
        .join("\n");
    let e = error_of(&with_trainee, Layout::Wide);
    assert!(
        e.starts_with("t.csv:2:") && e.contains("trainee id must be"),
        "{e}"
    );
    assert_eq!(stored_counts(&db), (0, 0));
}

#[test]
fn an_import_never_renames_a_stored_trainee() {
    let dir = tempfile::tempdir().expect("tmp");
    let db = Storage::open(&dir.path().join("x.db")).expect("db");
    db.enrol("vortex-fx-a", "Ann Operator", 1)
        .expect("enrolled");
    let f = wide(WIDE).expect("reads");
    let report =
        vortex::store_imported(&db, &f.sessions, "wide.csv", &Rubric::arc_swipe()).expect("stored");
    assert!(
        report[0].existing_trainee,
        "reported as added to the stored trainee"
    );
    assert!(!report[1].existing_trainee);
    let trainees = db.trainees().expect("list");
    let ann = trainees
        .iter()
        .find(|t| t.id == "vortex-fx-a")
        .expect("there");
    assert_eq!(
        (ann.name.as_str(), ann.enrolled, ann.sessions),
        ("Ann Operator", true, 1)
    );
}

/// The real Vortex sessions (workplace reference data, never copied here):
/// read from their track pressures, the course runs clockwise right round
/// the machine and ends where it started (docs/SIMULATOR.md, "The real
/// course's bearings"). Skipped where the file is absent.
#[test]
fn the_shared_vortex_sessions_course_runs_clockwise_round_the_machine_back_to_its_start() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/vortex/sessions_wide.csv"
    );
    let Ok(text) = std::fs::read_to_string(path) else {
        eprintln!("note: {path} is absent; the real course's reading is skipped");
        return;
    };
    let read = vortex::read(&text, path, Some(Layout::Wide)).expect("reads");
    let course = vortex::bearing::read_course(&read.sessions).expect("a reading");
    let deg: Vec<f64> = course
        .goals
        .iter()
        .map(|g| g.expect("every goal read").to_degrees())
        .collect();
    assert_eq!(deg.len(), 11);
    assert!(deg[0].abs() < 10.0, "the start is ahead: {deg:?}");
    for w in deg.windows(2) {
        assert!(
            w[1] < w[0] + 15.0,
            "no goal far back against the loop: {deg:?}"
        );
    }
    let end = course.end.expect("the end read").to_degrees();
    assert!(
        (-370.0..-340.0).contains(&(end - deg[0])),
        "a whole turn clockwise back to the start: {end}"
    );
}
