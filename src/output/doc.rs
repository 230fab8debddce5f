//! Column documents: a layout rendered as JSON for tools and as Markdown for people.
//!
//! The caller commits the rendered documents under `schemas/` and a drift test compares
//! them with a fresh rendering, so the documents cannot fall behind the code.

use serde::Serialize;

use super::layout::TableLayout;

#[derive(Serialize)]
struct Document<'a> {
    table: &'a str,
    format: &'static str,
    columns: Vec<Column<'a>>,
}

#[derive(Serialize)]
struct Column<'a> {
    name: &'a str,
    arrow_type: String,
    nullable: bool,
    unit: Option<&'a str>,
    description: &'a str,
}

/// The layout of table `table` as a JSON document: for each column in file order, its
/// name, Arrow type (as Arrow prints it, e.g. `UInt64`), nullability, unit (or `null`)
/// and description.
///
/// The output is pretty-printed with a final newline and depends only on the layout, so
/// it can be committed and drift-tested byte for byte.
pub fn layout_json(layout: &TableLayout, table: &str) -> String {
    let doc = Document {
        table,
        format: "parquet",
        columns: layout
            .columns()
            .iter()
            .map(|c| Column {
                name: &c.name,
                arrow_type: c.kind.arrow_type().to_string(),
                nullable: c.nullable,
                unit: c.unit.as_deref(),
                description: &c.doc,
            })
            .collect(),
    };
    let mut text = serde_json::to_string_pretty(&doc).expect("a column document always serialises");
    text.push('\n');
    text
}

/// The layout of table `table` as a Markdown table, for people reading the repository.
pub fn layout_markdown(layout: &TableLayout, table: &str) -> String {
    let mut text = format!(
        "# Table `{table}`\n\nOne Parquet dataset folder of `part-NNNNN.parquet` files; \
         columns in file order.\n\n| column | Arrow type | nullable | unit | description |\n\
         |---|---|---|---|---|\n"
    );
    for c in layout.columns() {
        text.push_str(&format!(
            "| `{}` | {} | {} | {} | {} |\n",
            c.name,
            c.kind.arrow_type(),
            if c.nullable { "yes" } else { "no" },
            c.unit.as_deref().unwrap_or("–"),
            c.doc.replace('|', "\\|"),
        ));
    }
    text.push_str(CHECKSUM_NOTE);
    text
}

/// What the footer checksum covers, said once for every table's document.
const CHECKSUM_NOTE: &str = "\n## Checksum\n\nEach part's footer holds `dfsim.data_crc32`, the CRC32 \
(IEEE, 8 hex digits) of its first `dfsim.data_bytes` bytes: the magic and every data and \
dictionary page of every row group. dfsim verifies it whenever it opens a part and names a \
part that fails it as corrupt. Not covered: the page indexes and the footer itself, where a \
flipped byte is caught by the Thrift decoder or the layout check in most cases but not all. \
Parts without the key (written by other tools or an older dfsim) are read unchecked, except \
for page CRCs their writer stored.\n";
