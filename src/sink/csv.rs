//! A sink that writes each frame it is handed as `DIR/frame_NNNNNN.csv`: one row per
//! fluid particle (in id order), the columns `id,x,y,vx,vy` and then every field of the
//! registry ([`crate::fields::FIELDS`]) by name, SI units, flags as 0 and 1.

use super::{Sink, SinkError};
use crate::fields::{FIELDS, FieldSet};
use crate::frame::Frame;
use std::io::Write;
use std::path::PathBuf;

/// See the module docs.
pub struct CsvSink {
    dir: PathBuf,
    frames: u64,
}

impl CsvSink {
    /// Write into `dir` (created if missing).
    pub fn new(dir: PathBuf) -> Result<CsvSink, SinkError> {
        std::fs::create_dir_all(&dir).map_err(|e| SinkError {
            sink: "csv",
            message: format!("cannot create the directory {}: {e}", dir.display()),
        })?;
        Ok(CsvSink { dir, frames: 0 })
    }

    /// The header line.
    pub fn header() -> String {
        let mut h = String::from("id,x,y,vx,vy");
        for f in &FIELDS {
            h.push(',');
            h.push_str(f.name);
        }
        h
    }
}

impl Sink for CsvSink {
    fn fields(&self) -> FieldSet {
        FieldSet::ALL
    }

    fn frame(&mut self, f: &Frame) -> Result<(), SinkError> {
        let path = self.dir.join(format!("frame_{:06}.csv", self.frames));
        let err = |e: std::io::Error| SinkError {
            sink: "csv",
            message: format!("cannot write {}: {e}", path.display()),
        };
        let file = std::fs::File::create(&path).map_err(err)?;
        let mut w = std::io::BufWriter::new(file);
        writeln!(w, "{}", CsvSink::header()).map_err(err)?;
        let columns: Vec<Option<&[f64]>> = FIELDS.iter().map(|i| f.field(i.field)).collect();
        for i in 0..f.len() {
            let (x, v) = (f.position[i], f.velocity[i]);
            write!(w, "{i},{:e},{:e},{:e},{:e}", x.x, x.y, v.x, v.y).map_err(err)?;
            for c in &columns {
                match c {
                    Some(c) => write!(w, ",{:e}", c[i]).map_err(err)?,
                    None => write!(w, ",").map_err(err)?,
                }
            }
            writeln!(w).map_err(err)?;
        }
        w.flush().map_err(err)?;
        self.frames += 1;
        Ok(())
    }

    fn note(&self) -> Option<String> {
        Some(format!(
            "wrote {} CSV frames into {}",
            self.frames,
            self.dir.display()
        ))
    }
}
