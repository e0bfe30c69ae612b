//! docs/NETWORK.md's layout table is the code's (`offset_of!`), not a copy that drifts.

#[test]
fn the_network_doc_shows_the_layout_table_of_the_code() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/NETWORK.md");
    let doc = std::fs::read_to_string(path).expect("docs/NETWORK.md");
    let table = floe_zenoh::layout::markdown();
    assert!(
        doc.contains(&table),
        "docs/NETWORK.md's layout table differs from the code; it should read:\n{table}"
    );
}
