//! JSON Schemas of the documents the commands print, derived from their types.

use schemars::JsonSchema;

/// The JSON Schema (draft 2020-12) of `T`, titled `title`.
pub fn schema_of<T: JsonSchema>(title: &str) -> serde_json::Value {
    let mut value = schemars::generate::SchemaSettings::draft2020_12()
        .into_generator()
        .into_root_schema_for::<T>()
        .to_value();
    if let Some(object) = value.as_object_mut() {
        object.insert("title".into(), title.into());
    }
    value
}
