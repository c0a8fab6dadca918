//! Reading a recording back, damaged ones included: the file's records are walked one by one
//! (chunks opened with the `mcap` crate), so the first bad record is named by its offset and
//! everything before it can still be used (`--salvage`).

use mcap::records::Record;
use std::collections::BTreeMap;

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

#[derive(Clone, Debug)]
pub struct ChannelInfo {
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
}

#[derive(Clone, Debug)]
pub struct Message {
    pub channel: u16,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// Where a file stops being readable, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Damage {
    pub offset: u64,
    pub what: String,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "bad record at byte offset {}: {}",
            self.offset, self.what
        )
    }
}

#[derive(Debug, Default)]
pub struct Recording {
    pub channels: BTreeMap<u16, ChannelInfo>,
    pub messages: Vec<Message>,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// None: the file is whole (it ends with its data-end record and footer).
    pub damage: Option<Damage>,
    pub len: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("not an MCAP file (it does not start with the MCAP magic)")]
    NotMcap,
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

impl Recording {
    /// Messages of one topic, in file order.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a Message> + 'a {
        let ids: Vec<u16> = self
            .channels
            .iter()
            .filter(|(_, c)| c.topic == topic)
            .map(|(id, _)| *id)
            .collect();
        self.messages
            .iter()
            .filter(move |m| ids.contains(&m.channel))
    }

    pub fn channel_of(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.values().find(|c| c.topic == topic)
    }
}

pub fn read_file(path: &std::path::Path) -> Result<Recording, ReadError> {
    read(&std::fs::read(path)?)
}

pub fn read(buf: &[u8]) -> Result<Recording, ReadError> {
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        return Err(ReadError::NotMcap);
    }
    let mut rec = Recording {
        len: buf.len() as u64,
        ..Recording::default()
    };
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut o = MAGIC.len();
    let damage = |offset: usize, what: String| {
        Some(Damage {
            offset: offset as u64,
            what,
        })
    };
    loop {
        if o == buf.len() {
            rec.damage = damage(
                o,
                "the file ends without its footer (recorder killed?)".into(),
            );
            break;
        }
        if buf.len() - o < 9 {
            rec.damage = damage(o, "a record header is cut off (file truncated)".into());
            break;
        }
        let op = buf[o];
        let len = u64::from_le_bytes(buf[o + 1..o + 9].try_into().expect("8 bytes"));
        if len > (buf.len() - o - 9) as u64 {
            rec.damage = damage(
                o,
                format!("a record of {len} bytes runs past the end of the file (truncated)"),
            );
            break;
        }
        let body = &buf[o + 9..o + 9 + len as usize];
        let r = match mcap::read::parse_record(op, body) {
            Ok(r) => r,
            Err(e) => {
                rec.damage = damage(o, format!("record (opcode {op:#04x}) does not parse: {e}"));
                break;
            }
        };
        let mut end = false;
        let mut on = |r: Record<'_>, rec: &mut Recording| match r {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                let (name, enc) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                rec.channels.insert(
                    c.id,
                    ChannelInfo {
                        topic: c.topic,
                        message_encoding: c.message_encoding,
                        schema_name: name,
                        schema_encoding: enc,
                    },
                );
            }
            Record::Message { header, data } => rec.messages.push(Message {
                channel: header.channel_id,
                log_time: header.log_time,
                data: data.into_owned(),
            }),
            Record::Metadata(m) => {
                rec.metadata.insert(m.name, m.metadata);
            }
            _ => {}
        };
        match r {
            Record::Chunk { header, data } => {
                let reader = match mcap::read::ChunkReader::new(header, &data) {
                    Ok(r) => r,
                    Err(e) => {
                        rec.damage = damage(o, format!("chunk cannot be opened: {e}"));
                        break;
                    }
                };
                let mut bad = None;
                for r in reader {
                    match r {
                        Ok(r) => on(r, &mut rec),
                        Err(e) => {
                            bad = Some(format!("chunk is corrupt: {e}"));
                            break;
                        }
                    }
                }
                if let Some(what) = bad {
                    rec.damage = damage(o, what);
                    break;
                }
            }
            Record::DataEnd(_) | Record::Footer(_) => end = true,
            r => on(r, &mut rec),
        }
        if end {
            break;
        }
        o += 9 + len as usize;
    }
    Ok(rec)
}
