//! CSV export: flattening and quoting by hand-worked examples.

use replay::export::{csv_cell, flatten, topic_file_name, Columns, CsvTable};
use serde_json::json;

#[test]
fn nested_objects_and_arrays_flatten_to_dotted_indexed_columns() {
    let v = json!({"t": 1.5, "pose": {"x": 1, "y": -2}, "targets": [{"x": 3}, {"x": 4}], "ok": true, "n": null});
    let flat = flatten(&v);
    let get = |k: &str| flat.iter().find(|(n, _)| n == k).map(|(_, c)| c.as_str());
    assert_eq!(get("t"), Some("1.5"));
    assert_eq!(get("pose.x"), Some("1"));
    assert_eq!(get("pose.y"), Some("-2"));
    assert_eq!(get("targets.0.x"), Some("3"));
    assert_eq!(get("targets.1.x"), Some("4"));
    assert_eq!(get("ok"), Some("true"));
    assert_eq!(get("n"), Some(""));
    assert_eq!(flat.len(), 7);
}

#[test]
fn rows_with_fewer_array_items_leave_cells_empty() {
    let a = json!({"targets": [{"x": 1}, {"x": 2}], "s": "a,\"b\""});
    let b = json!({"targets": [{"x": 5}]});
    let mut columns = Columns::default();
    columns.observe(&a);
    columns.observe(&b);
    let mut table = CsvTable::new(Vec::new(), columns).unwrap();
    table.write_row(0.5, &a).unwrap();
    table.write_row(1.0, &b).unwrap();
    let text = String::from_utf8(table.finish().unwrap()).unwrap();
    let mut cols: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    cols.sort();
    assert_eq!(cols, ["log_time", "s", "targets.0.x", "targets.1.x"]);
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let row_b: Vec<&str> = text.lines().nth(2).unwrap().split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
    assert_eq!(row_b[at("targets.0.x")], "5");
    assert_eq!(row_b[at("targets.1.x")], "");
    assert_eq!(row_b[at("log_time")], "1");
    assert!(text.contains("\"a,\"\"b\"\"\""), "{text}");
}

#[test]
fn cells_and_file_names_are_safe() {
    assert_eq!(csv_cell("plain"), "plain");
    assert_eq!(csv_cell("x\ny"), "\"x\ny\"");
    assert_eq!(topic_file_name("/vehicle/fix"), "vehicle_fix.csv");
    assert_eq!(topic_file_name("/"), "topic.csv");
}
