//! The objects of a TDMS file (root, groups, channels) as its segments' metadata define them,
//! and the object list of the last segment.

use std::collections::HashMap;

use crate::core::error::TdmsKind;

use super::meta::{Meta, Prop};
use super::types::type_name;

pub(super) const INDEX_NONE: u32 = 0xFFFF_FFFF;
const INDEX_SAME: u32 = 0;
const INDEX_DAQMX: [u32; 2] = [0x1269, 0x126A];

/// A TDMS object (root, group or channel) as known so far.
#[derive(Debug, Clone)]
pub(super) struct Obj {
    /// `Group/Channel`, `Group`, or empty for the root.
    pub(super) name: String,
    pub(super) depth: usize,
    /// Data type code and values per chunk of its last raw data index.
    pub(super) index: Option<(u32, u64)>,
    pub(super) props: Vec<(String, Prop)>,
}

impl Obj {
    pub(super) fn prop(&self, key: &str) -> Option<&Prop> {
        self.props.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }

    /// Set a property. One that defines a channel's samples (its clock, unit or scaling) may
    /// not change once set: the samples before the change would be read with the new value, or
    /// those after it with the old one. The previous value is returned when it changes.
    fn set_prop(&mut self, key: String, value: Prop) -> Option<(String, Prop, Prop)> {
        match self.props.iter_mut().find(|(k, _)| *k == key) {
            Some(p) => {
                // A number restated is compared by its bits (NaN restated is no change).
                let same = match (&p.1, &value) {
                    (Prop::Num(a), Prop::Num(b)) => a.to_bits() == b.to_bits(),
                    (a, b) => a == b,
                };
                let changed = (!same && self.depth == 2 && defines_samples(&key))
                    .then(|| (key.clone(), p.1.clone(), value.clone()));
                p.1 = value;
                changed
            }
            None => {
                self.props.push((key, value));
                None
            }
        }
    }
}

/// The properties that define how a channel's raw values become samples: its clock, its unit and
/// its NI scaling.
fn defines_samples(key: &str) -> bool {
    matches!(
        key,
        "wf_increment" | "unit_string" | "NI_Scaling_Status" | "NI_Number_Of_Scales"
    ) || (key.starts_with("NI_Scale[") && !key.ends_with("_Descriptor"))
}

/// An object path `/'Group'/'Channel'` as its components (quotes doubled inside names).
fn path_parts(path: &str) -> Vec<String> {
    let mut parts = Vec::new();
    let b: Vec<char> = path.chars().collect();
    let mut i = 0;
    while i < b.len() {
        if b[i] == '/' && b.get(i + 1) == Some(&'\'') {
            i += 2;
            let mut name = String::new();
            while i < b.len() {
                if b[i] == '\'' {
                    if b.get(i + 1) == Some(&'\'') {
                        name.push('\'');
                        i += 2;
                        continue;
                    }
                    i += 1;
                    break;
                }
                name.push(b[i]);
                i += 1;
            }
            parts.push(name);
        } else {
            i += 1;
        }
    }
    parts
}

/// The objects defined so far, by their place in the file's order of definition.
#[derive(Debug, Default)]
pub(super) struct Objects {
    objs: Vec<Obj>,
    by_path: HashMap<String, usize>,
    /// The last segment's object list: (object, has data).
    pub(super) list: Vec<(usize, bool)>,
}

impl std::ops::Index<usize> for Objects {
    type Output = Obj;
    fn index(&self, o: usize) -> &Obj {
        &self.objs[o]
    }
}

impl Objects {
    pub(super) fn iter(&self) -> impl Iterator<Item = &Obj> {
        self.objs.iter()
    }

    /// Update the objects and the object list from one segment's metadata. Errors carry their
    /// offset in the metadata.
    pub(super) fn parse_metadata(
        &mut self,
        buf: &[u8],
        be: bool,
        new_list: bool,
        seg: u64,
    ) -> Result<(), Box<(usize, TdmsKind)>> {
        let mut m = Meta::new(buf, be);
        let bad = |what: String| TdmsKind::BadSegment { segment: seg, what };
        let mut list = if new_list {
            Vec::new()
        } else {
            self.list.clone()
        };
        // Where each object sits in the list (a search of the list per object would make a
        // file of many channels quadratic).
        let mut place: std::collections::HashMap<usize, usize> =
            list.iter().enumerate().map(|(i, (o, _))| (*o, i)).collect();
        let n_objects = m.u32().map_err(|e| Box::new((0, bad(e))))?;
        for k in 0..n_objects {
            let at = m.pos;
            let path = m.string().map_err(|e| Box::new((at, bad(e))))?;
            let id = match self.by_path.get(&path) {
                Some(&id) => id,
                None => {
                    let parts = path_parts(&path);
                    self.objs.push(Obj {
                        name: parts.join("/"),
                        depth: parts.len(),
                        index: None,
                        props: vec![],
                    });
                    self.by_path.insert(path.clone(), self.objs.len() - 1);
                    self.objs.len() - 1
                }
            };
            let at = m.pos;
            let index = m.u32().map_err(|e| Box::new((at, bad(e))))?;
            let has = match index {
                INDEX_NONE => false,
                INDEX_SAME => {
                    if self.objs[id].index.is_none() {
                        return Err(Box::new((
                            at,
                            bad(format!(
                                "object `{}` reuses a raw data index it never had",
                                self.objs[id].name
                            )),
                        )));
                    }
                    true
                }
                i if INDEX_DAQMX.contains(&i) => {
                    return Err(Box::new((
                        at,
                        TdmsKind::Daqmx {
                            channel: self.objs[id].name.clone(),
                        },
                    )))
                }
                len => {
                    let parse = |m: &mut Meta| -> Result<(u32, u32, u64), String> {
                        if len < 20 {
                            return Err(format!("raw data index of {len} bytes (at least 20)"));
                        }
                        let code = m.u32()?;
                        let dim = m.u32()?;
                        let n = m.u64()?;
                        m.take(len as usize - 20)?;
                        Ok((code, dim, n))
                    };
                    let (code, dim, n) = parse(&mut m).map_err(|e| Box::new((at, bad(e))))?;
                    if dim != 1 {
                        return Err(Box::new((
                            at,
                            bad(format!(
                                "object `{}` has array dimension {dim} (TDMS defines 1)",
                                self.objs[id].name
                            )),
                        )));
                    }
                    if let Some((old, _)) = self.objs[id].index {
                        if old != code {
                            return Err(Box::new((
                                at,
                                TdmsKind::TypeChange {
                                    channel: self.objs[id].name.clone(),
                                    segment: seg,
                                    from: type_name(old),
                                    to: type_name(code),
                                },
                            )));
                        }
                    }
                    self.objs[id].index = Some((code, n));
                    true
                }
            };
            match place.get(&id) {
                Some(&i) => list[i].1 = has,
                None => {
                    place.insert(id, list.len());
                    list.push((id, has));
                }
            }
            let at = m.pos;
            let n_props = m.u32().map_err(|e| Box::new((at, bad(e))))?;
            for _ in 0..n_props {
                let at = m.pos;
                let r = (|| {
                    let key = m.string()?;
                    let code = m.u32()?;
                    let value = m.prop(code).map_err(|e| format!("property `{key}`: {e}"))?;
                    Ok::<_, String>((key, value))
                })();
                let (key, value) = r.map_err(|e| {
                    Box::new((at, bad(format!("object {k} `{}`: {e}", self.objs[id].name))))
                })?;
                if let Some((property, from, to)) = self.objs[id].set_prop(key, value) {
                    return Err(Box::new((
                        at,
                        TdmsKind::PropertyChange {
                            channel: self.objs[id].name.clone(),
                            property,
                            segment: seg,
                            from: from.show(),
                            to: to.show(),
                        },
                    )));
                }
            }
        }
        self.list = list;
        Ok(())
    }
}
