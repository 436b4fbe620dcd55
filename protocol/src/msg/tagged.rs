//! How the protocol's tagged unions (a command, an event kind) are read.

use serde::Deserialize;

/// A tagged union (command, event kind) read only from a CBOR map with a `kind` key: serde's
/// derive would also take an array whose first element is the tag (`["hold"]`), which the
/// protocol does not allow (§3).
pub(super) fn tagged_map<'de, D, T>(d: D) -> Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
    T: serde::de::DeserializeOwned,
{
    use serde::de::Error;
    let v = ciborium::Value::deserialize(d)?;
    if !v.is_map() {
        return Err(D::Error::custom("a tagged union must be a CBOR map with a text `kind`"));
    }
    v.deserialized().map_err(D::Error::custom)
}
