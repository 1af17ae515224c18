//! A sink that writes each frame it is handed as `DIR/frame_NNNNNN.csv`: one row per
//! fluid particle (in id order), the columns `id,x,y,vx,vy` and then every field of the
//! registry ([`crate::fields::FIELDS`]) by name, SI units, flags as 0 and 1. Beside them
//! `DIR/frames.csv` indexes the frames: `frame,file,step,time,dt` (time and dt in s).
//! In a scene with walls, `DIR/frame_NNNNNN_walls.csv` beside each frame has one row per
//! wall particle: `wall,x,y` and the fields a wall model computes
//! ([`crate::fields::FieldInfo::wall`]: `pressure`, `density`, `speed`, `pressure_error`).

use super::{Sink, SinkError};
use crate::fields::{FIELDS, FieldSet};
use crate::frame::Frame;
use std::io::Write;
use std::path::PathBuf;

/// See the module docs.
pub struct CsvSink {
    dir: PathBuf,
    frames: u64,
    index: std::io::BufWriter<std::fs::File>,
    fields: FieldSet,
}

/// The index's name in the directory.
pub const INDEX: &str = "frames.csv";

impl CsvSink {
    /// Write into `dir` (created if missing).
    pub fn new(dir: PathBuf) -> Result<CsvSink, SinkError> {
        std::fs::create_dir_all(&dir).map_err(|e| SinkError {
            sink: "csv",
            message: format!("cannot create the directory {}: {e}", dir.display()),
        })?;
        let path = dir.join(INDEX);
        let err = |e: std::io::Error| SinkError {
            sink: "csv",
            message: format!("cannot write {}: {e}", path.display()),
        };
        let mut index = std::io::BufWriter::new(std::fs::File::create(&path).map_err(err)?);
        writeln!(index, "frame,file,step,time,dt").map_err(err)?;
        index.flush().map_err(err)?;
        Ok(CsvSink {
            dir,
            frames: 0,
            index,
            fields: FieldSet::RECORDED,
        })
    }

    /// Write these fields too (the colour field, or the applied operators' errors); a
    /// field a frame does not carry is an empty column.
    pub fn with_fields(mut self, fields: FieldSet) -> CsvSink {
        self.fields = self.fields.union(fields);
        self
    }

    /// The wall particles' file of the frame being written.
    fn walls(&self, f: &Frame) -> Result<(), SinkError> {
        let path = self.dir.join(format!("frame_{:06}_walls.csv", self.frames));
        let err = |e: std::io::Error| SinkError {
            sink: "csv",
            message: format!("cannot write {}: {e}", path.display()),
        };
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path).map_err(err)?);
        write!(w, "wall,x,y").map_err(err)?;
        for (field, _) in &f.wall_fields {
            write!(w, ",{}", field.name()).map_err(err)?;
        }
        writeln!(w).map_err(err)?;
        for (k, x) in f.walls.iter().enumerate() {
            write!(w, "{k},{:e},{:e}", x.x, x.y).map_err(err)?;
            for (_, v) in &f.wall_fields {
                write!(w, ",{:e}", v[k]).map_err(err)?;
            }
            writeln!(w).map_err(err)?;
        }
        w.flush().map_err(err)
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
        self.fields
    }

    fn frame(&mut self, f: &Frame) -> Result<(), SinkError> {
        let name = format!("frame_{:06}.csv", self.frames);
        let path = self.dir.join(&name);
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
        if !f.wall_fields.is_empty() {
            self.walls(f)?;
        }
        // the index line once the frame's file is whole, flushed so that a run stopped at
        // any point leaves an index of the frames written
        writeln!(
            self.index,
            "{},{name},{},{:e},{:e}",
            self.frames, f.step, f.time, f.dt
        )
        .and_then(|_| self.index.flush())
        .map_err(|e| SinkError {
            sink: "csv",
            message: format!("cannot write {}: {e}", self.dir.join(INDEX).display()),
        })?;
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
