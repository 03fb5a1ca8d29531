//! The streaming table writer: Parquet and CSV read back with independent readers.

use crate::common::temp;
use parquet::basic::{Compression, LogicalType, Repetition, Type as PhysicalType};
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::record::Field;
use quadctl::output::table::{Column, ColumnType, Schema, TableError, TableWriter, Value};

/// SplitMix64, to make varied values reproducibly.
fn mix(i: u64, salt: u64) -> u64 {
    let mut z = i
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(salt.wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const EDGE_F64: [f64; 10] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    -0.0,
    0.0,
    5e-324,
    f64::MAX,
    f64::MIN_POSITIVE,
    0.1,
    -1.0 / 3.0,
];

/// The expected row `i`: (f64, nullable f64, i64, u64, string).
fn expected(i: u64) -> (f64, Option<f64>, i64, u64, String) {
    let f = if i < EDGE_F64.len() as u64 {
        EDGE_F64[i as usize]
    } else {
        // Any bit pattern that is a finite number.
        let x = f64::from_bits(mix(i, 1));
        if x.is_finite() { x } else { i as f64 * 0.25 }
    };
    let n = match i % 7 {
        0 => None,
        3 => Some(f64::NAN),
        _ => Some((mix(i, 2) >> 11) as f64 / (1u64 << 53) as f64 - 0.5),
    };
    let k = match i {
        0 => i64::MIN,
        1 => i64::MAX,
        _ => mix(i, 3) as i64,
    };
    let u = match i {
        0 => u64::MAX,
        1 => 0,
        2 => 1 << 63,
        _ => mix(i, 4),
    };
    let s = match i % 6 {
        0 => String::new(),
        1 => format!("run,{i}"),
        2 => format!("say \"{i}\""),
        3 => format!("line\n{i}\r\nnext"),
        4 => format!("ünïcødé λ {i} ✓"),
        _ => format!("plain-{i}"),
    };
    (f, n, k, u, s)
}

fn schema() -> Schema {
    Schema::new(vec![
        Column::new("f", ColumnType::F64),
        Column::new("maybe", ColumnType::NullableF64),
        Column::new("signed", ColumnType::I64),
        Column::new("unsigned", ColumnType::U64),
        Column::new("label, with \"quotes\"", ColumnType::Utf8),
    ])
    .unwrap()
}

fn same_f64(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

const ROWS: u64 = 10_000;
const GROUP: usize = 1024;

#[test]
fn ten_thousand_rows_read_back_from_parquet_and_csv() {
    let d = temp("roundtrip");
    let (csv_path, pq_path) = (d.join("runs.csv"), d.join("runs.parquet"));
    let mut w = TableWriter::create(schema(), Some(&csv_path), Some(&pq_path), GROUP).unwrap();
    for i in 0..ROWS {
        let (f, n, k, u, s) = expected(i);
        w.push(&[f.into(), n.into(), k.into(), u.into(), s.as_str().into()])
            .unwrap();
        if i == 5000 {
            // Not yet under the final names.
            assert!(!csv_path.exists() && !pq_path.exists());
        }
    }
    assert_eq!(w.rows(), ROWS);
    assert_eq!(w.finish().unwrap(), ROWS);
    // Only the two final files remain (no temporaries).
    let mut names: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["runs.csv", "runs.parquet"]);

    // Parquet: schema.
    let reader = SerializedFileReader::try_from(std::fs::File::open(&pq_path).unwrap()).unwrap();
    let meta = reader.metadata();
    let descr = meta.file_metadata().schema_descr();
    let want: [(&str, PhysicalType, Option<LogicalType>, Repetition); 5] = [
        ("f", PhysicalType::DOUBLE, None, Repetition::REQUIRED),
        ("maybe", PhysicalType::DOUBLE, None, Repetition::OPTIONAL),
        (
            "signed",
            PhysicalType::INT64,
            Some(LogicalType::integer(64, true)),
            Repetition::REQUIRED,
        ),
        (
            "unsigned",
            PhysicalType::INT64,
            Some(LogicalType::integer(64, false)),
            Repetition::REQUIRED,
        ),
        (
            "label, with \"quotes\"",
            PhysicalType::BYTE_ARRAY,
            Some(LogicalType::String),
            Repetition::REQUIRED,
        ),
    ];
    assert_eq!(descr.num_columns(), want.len());
    for (i, (name, physical, logical, repetition)) in want.iter().enumerate() {
        let c = descr.column(i);
        assert_eq!(c.name(), *name);
        assert_eq!(c.physical_type(), *physical, "{name}");
        assert_eq!(c.logical_type_ref(), logical.as_ref(), "{name}");
        assert_eq!(
            c.self_type().get_basic_info().repetition(),
            *repetition,
            "{name}"
        );
    }
    // Row groups of at most GROUP rows, snappy-compressed.
    assert_eq!(meta.file_metadata().num_rows(), ROWS as i64);
    assert_eq!(meta.num_row_groups(), (ROWS as usize).div_ceil(GROUP));
    for rg in meta.row_groups() {
        assert!(rg.num_rows() <= GROUP as i64);
        for c in rg.columns() {
            assert_eq!(c.compression(), Compression::SNAPPY);
        }
    }

    // Parquet: every value.
    let mut parquet_rows = Vec::with_capacity(ROWS as usize);
    for (i, row) in reader.into_iter().enumerate() {
        let row = row.unwrap();
        let fields: Vec<Field> = row.get_column_iter().map(|(_, f)| f.clone()).collect();
        let (f, n, k, u, s) = expected(i as u64);
        let Field::Double(pf) = fields[0] else {
            panic!("row {i}: {:?}", fields[0])
        };
        assert!(same_f64(pf, f), "row {i}: {pf} vs {f}");
        let pn = match &fields[1] {
            Field::Null => None,
            Field::Double(x) => Some(*x),
            other => panic!("row {i}: {other:?}"),
        };
        assert_eq!(pn.is_some(), n.is_some(), "row {i}");
        if let (Some(a), Some(b)) = (pn, n) {
            assert!(same_f64(a, b), "row {i}");
        }
        assert_eq!(fields[2], Field::Long(k), "row {i}");
        assert_eq!(fields[3], Field::ULong(u), "row {i}");
        assert_eq!(fields[4], Field::Str(s.clone()), "row {i}");
        parquet_rows.push((pf, pn, k, u, s));
    }
    assert_eq!(parquet_rows.len(), ROWS as usize);
    assert_eq!(parquet_rows.iter().filter(|r| r.1.is_none()).count(), 1429);

    // CSV, with the csv crate, against the Parquet values, exactly.
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_path(&csv_path)
        .unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header, want.map(|w| w.0.to_string()));
    let mut n_rows = 0;
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.unwrap();
        assert_eq!(rec.len(), 5);
        let (pf, pn, k, u, s) = &parquet_rows[i];
        let cf: f64 = rec[0].parse().unwrap();
        assert!(same_f64(cf, *pf), "row {i}: {} vs {pf}", &rec[0]);
        let cn: Option<f64> = if rec[1].is_empty() {
            None
        } else {
            Some(rec[1].parse().unwrap())
        };
        assert_eq!(cn.is_some(), pn.is_some(), "row {i}");
        if let (Some(a), Some(b)) = (cn, pn) {
            assert!(same_f64(a, *b), "row {i}");
        }
        assert_eq!(rec[2].parse::<i64>().unwrap(), *k);
        assert_eq!(rec[3].parse::<u64>().unwrap(), *u);
        assert_eq!(&rec[4], s.as_str());
        n_rows += 1;
    }
    assert_eq!(n_rows, ROWS);
    // The spelling of the specials and the shortest round-trip form.
    let raw: Vec<String> = csv::Reader::from_path(&csv_path)
        .unwrap()
        .records()
        .take(10)
        .map(|r| r.unwrap()[0].to_string())
        .collect();
    assert_eq!(
        raw,
        [
            "NaN",
            "inf",
            "-inf",
            "-0.0",
            "0.0",
            "5e-324",
            "1.7976931348623157e308",
            "2.2250738585072014e-308",
            "0.1",
            "-0.3333333333333333"
        ]
    );
    let text = std::fs::read_to_string(&csv_path).unwrap();
    assert!(text.lines().nth(1).unwrap().starts_with("NaN,,"));
    assert!(text.starts_with("f,maybe,signed,unsigned,\"label, with \"\"quotes\"\"\"\n"));
}

#[test]
fn an_unfinished_writer_leaves_no_file() {
    let d = temp("unfinished");
    let (csv_path, pq_path) = (d.join("t.csv"), d.join("t.parquet"));
    let mut w = TableWriter::create(schema(), Some(&csv_path), Some(&pq_path), 100).unwrap();
    for i in 0..1000 {
        let (f, n, k, u, s) = expected(i);
        w.push(&[f.into(), n.into(), k.into(), u.into(), s.as_str().into()])
            .unwrap();
    }
    let pid = std::process::id();
    let tmp_csv = d.join(format!(".t.csv.tmp-{pid}"));
    let tmp_pq = d.join(format!(".t.parquet.tmp-{pid}"));
    assert!(tmp_csv.exists() && tmp_pq.exists());
    assert!(!csv_path.exists() && !pq_path.exists());
    drop(w);
    assert!(!csv_path.exists() && !pq_path.exists());
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
}

#[test]
fn bad_rows_and_schemas_are_refused() {
    assert!(matches!(Schema::new(vec![]), Err(TableError::EmptySchema)));
    assert!(matches!(
        Schema::new(vec![
            Column::new("a", ColumnType::F64),
            Column::new("a", ColumnType::I64)
        ]),
        Err(TableError::DuplicateColumn { .. })
    ));
    assert!(matches!(
        Schema::new(vec![Column::new("", ColumnType::F64)]),
        Err(TableError::EmptyColumnName { index: 0 })
    ));
    let d = temp("bad");
    assert!(matches!(
        TableWriter::create(schema(), None, None, 10),
        Err(TableError::NoTarget)
    ));
    assert!(matches!(
        TableWriter::create(schema(), Some(&d.join("x.csv")), None, 0),
        Err(TableError::ZeroRowGroup)
    ));
    let path = d.join("only.parquet");
    let mut w = TableWriter::create(schema(), None, Some(&path), 10).unwrap();
    let e = w.push(&[Value::F64(1.0)]).unwrap_err();
    assert!(matches!(
        e,
        TableError::RowLength {
            row: 0,
            expected: 5,
            found: 1
        }
    ));
    let e = w
        .push(&[
            Value::Null,
            Value::Null,
            Value::I64(1),
            Value::U64(1),
            Value::Utf8("x"),
        ])
        .unwrap_err();
    assert!(
        matches!(&e, TableError::TypeMismatch { column, expected: ColumnType::F64, found: "null", .. } if column == "f"),
        "{e}"
    );
    let e = w
        .push(&[
            Value::F64(1.0),
            Value::Null,
            Value::U64(1),
            Value::U64(1),
            Value::Utf8("x"),
        ])
        .unwrap_err();
    assert!(matches!(
        e,
        TableError::TypeMismatch {
            expected: ColumnType::I64,
            ..
        }
    ));
    // A refused row writes nothing: a good row is row 0.
    w.push(&[
        Value::F64(2.0),
        Value::Null,
        Value::I64(-3),
        Value::U64(4),
        Value::Utf8("y"),
    ])
    .unwrap();
    assert_eq!(w.finish().unwrap(), 1);
    let reader = SerializedFileReader::try_from(std::fs::File::open(&path).unwrap()).unwrap();
    let rows: Vec<_> = reader.into_iter().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 1);
    let fields: Vec<Field> = rows[0].get_column_iter().map(|(_, f)| f.clone()).collect();
    assert_eq!(
        fields,
        [
            Field::Double(2.0),
            Field::Null,
            Field::Long(-3),
            Field::ULong(4),
            Field::Str("y".into())
        ]
    );
}
