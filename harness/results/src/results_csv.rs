//! `results.csv`: written during a run by a writer thread ([`CsvStream`]),
//! written from a run kept in memory ([`write_csv`]), and read back
//! ([`read_rows`]).

use harness_master::{Observer, RunResult};
use std::io::Write;
use std::path::Path;

fn header_text(columns: &[String]) -> std::io::Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    w.write_field("time")
        .and_then(|()| {
            for c in columns {
                w.write_field(c)?;
            }
            w.write_record(None::<&[u8]>)
        })
        .map_err(|e| std::io::Error::other(e.to_string()))?;
    w.into_inner().map_err(|e| std::io::Error::other(e.to_string()))
}

/// A row of numbers: no cell needs quoting ([`crate::number_text`]).
fn write_row(w: &mut impl Write, row: &[f64]) -> std::io::Result<()> {
    let mut text = [0u8; crate::number_text::MAX_LEN];
    for (k, &v) in row.iter().enumerate() {
        if k > 0 {
            w.write_all(b",")?;
        }
        let n = crate::number_text::format(v, &mut text);
        w.write_all(&text[..n])?;
    }
    w.write_all(b"\n")
}

/// Rows per block handed to the writer thread; the writer flushes each block.
const BLOCK_ROWS: usize = 1024;
/// Blocks in all: one filled by the run, the others written or waiting.
const BLOCKS: usize = 3;

/// The blocks between the run and the writer thread: a mutex and a
/// condition variable (futexes, which allocate nothing; a channel's first
/// wait in a thread allocates).
struct Exchange {
    queues: std::sync::Mutex<Queues>,
    changed: std::sync::Condvar,
}

struct Queues {
    /// Blocks to write, oldest first.
    full: std::collections::VecDeque<Vec<f64>>,
    /// Blocks written, for the run to fill again.
    empty: Vec<Vec<f64>>,
    /// The run hands over no more blocks.
    closed: bool,
    /// The writer stopped at an error.
    failed: bool,
}

impl Exchange {
    fn lock(&self) -> std::sync::MutexGuard<'_, Queues> {
        // Neither side panics holding the lock.
        self.queues.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn wait<'a>(&self, q: std::sync::MutexGuard<'a, Queues>) -> std::sync::MutexGuard<'a, Queues> {
        self.changed.wait(q).unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// The writer thread: formats and writes the blocks as they come, flushing
/// after each, and gives them back.
fn write_blocks(mut sink: impl Write, width: usize, x: &Exchange) -> std::io::Result<()> {
    loop {
        let mut block = {
            let mut q = x.lock();
            loop {
                if let Some(b) = q.full.pop_front() {
                    break b;
                }
                if q.closed {
                    return sink.flush();
                }
                q = x.wait(q);
            }
        };
        let written =
            block.chunks_exact(width).try_for_each(|row| write_row(&mut sink, row)).and_then(|()| sink.flush());
        block.clear();
        let mut q = x.lock();
        q.empty.push(block);
        q.failed = written.is_err();
        x.changed.notify_all();
        drop(q);
        written?;
    }
}

/// `results.csv` written during a run: an [`Observer`] of
/// [`harness_master::Master::run_observed`].
/// The run's thread only copies each row into a block of plain f64s; a
/// writer thread (named `results`) formats and writes the blocks and gives
/// them back (three blocks, allocated here: a row allocates nothing). The
/// first row is on disk before `row` returns, then each block of 1,024 rows
/// is flushed once written: a run an FMU crashes leaves its rows up to about
/// then. A stream dropped unfinished (the run failed) writes the rows it
/// holds. An error of the writer (disk full) stops it and is returned, with
/// the file's name, by the next `row` that hands over a block, or by `finish`.
pub struct CsvStream {
    path: std::path::PathBuf,
    width: usize,
    block: Vec<f64>,
    rows: u64,
    exchange: std::sync::Arc<Exchange>,
    writer: Option<std::thread::JoinHandle<std::io::Result<()>>>,
}

/// The stream observes a run's rows.
impl Observer for CsvStream {
    fn row(&mut self, t: f64, values: &[f64]) -> std::io::Result<()> {
        CsvStream::row(self, t, values)
    }
}

impl CsvStream {
    /// Creates the file, writes the header (`time`, then the column headers)
    /// and starts the writer.
    pub fn create(path: &Path, columns: &[String]) -> std::io::Result<CsvStream> {
        let file = std::fs::File::create(path).map_err(|e| Self::error(path, e))?;
        Self::to_writer(path, Box::new(file), columns)
    }

    /// As [`CsvStream::create`], into `w`; `path` names it in errors.
    fn to_writer(path: &Path, w: Box<dyn Write + Send>, columns: &[String]) -> std::io::Result<CsvStream> {
        let width = 1 + columns.len();
        let mut sink = std::io::BufWriter::with_capacity(1 << 16, w);
        sink.write_all(&header_text(columns)?).map_err(|e| Self::error(path, e))?;
        let mut empty = Vec::with_capacity(BLOCKS);
        empty.extend((1..BLOCKS).map(|_| Vec::with_capacity(BLOCK_ROWS * width)));
        let exchange = std::sync::Arc::new(Exchange {
            queues: std::sync::Mutex::new(Queues {
                full: std::collections::VecDeque::with_capacity(BLOCKS),
                empty,
                closed: false,
                failed: false,
            }),
            changed: std::sync::Condvar::new(),
        });
        let x = exchange.clone();
        let writer = std::thread::Builder::new()
            .name("results".into())
            .spawn(move || write_blocks(sink, width, &x))
            .map_err(|e| Self::error(path, e))?;
        Ok(CsvStream {
            path: path.to_path_buf(),
            width,
            block: Vec::with_capacity(BLOCK_ROWS * width),
            rows: 0,
            exchange,
            writer: Some(writer),
        })
    }

    fn error(path: &Path, e: std::io::Error) -> std::io::Error {
        std::io::Error::new(e.kind(), format!("writing {}: {e}", path.display()))
    }

    pub fn row(&mut self, t: f64, values: &[f64]) -> std::io::Result<()> {
        assert_eq!(1 + values.len(), self.width, "a row of {} values for {} columns", values.len(), self.width - 1);
        self.block.push(t);
        self.block.extend_from_slice(values);
        self.rows += 1;
        if self.rows == 1 {
            // On disk before the run steps.
            self.hand_over(BLOCKS)
        } else if self.block.len() == BLOCK_ROWS * self.width {
            self.hand_over(1)
        } else {
            Ok(())
        }
    }

    /// Hands the block to the writer and takes an empty one once `written`
    /// blocks are written and waiting (the writer may be behind). A writer
    /// that stopped: its error.
    fn hand_over(&mut self, written: usize) -> std::io::Result<()> {
        let x = self.exchange.clone();
        let mut q = x.lock();
        q.full.push_back(std::mem::take(&mut self.block));
        x.changed.notify_all();
        while q.empty.len() < written && !q.failed {
            q = x.wait(q);
        }
        if q.failed {
            drop(q);
            return self.close();
        }
        self.block = q.empty.pop().expect("waited for");
        Ok(())
    }

    /// Hands over the rows held, ends the writer and returns its error, if any.
    fn close(&mut self) -> std::io::Result<()> {
        let Some(writer) = self.writer.take() else { return Ok(()) };
        let mut q = self.exchange.lock();
        if !self.block.is_empty() {
            q.full.push_back(std::mem::take(&mut self.block));
        }
        q.closed = true;
        self.exchange.changed.notify_all();
        drop(q);
        match writer.join() {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(Self::error(&self.path, e)),
            Err(_) => Err(Self::error(&self.path, std::io::Error::other("the writer thread panicked"))),
        }
    }

    pub fn finish(mut self) -> std::io::Result<()> {
        self.close()
    }
}

impl Drop for CsvStream {
    /// A run that failed: its rows are written all the same.
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// The rows of a `results.csv` (as [`CsvStream`] or [`write_csv`] wrote
/// it) into `r.times` and `r.rows`, for the figures and plots after a run.
/// A cell that is not a number reads as NaN; a row whose time is not one,
/// or with another number of values than the header has columns, is an
/// error that names the file and the line. Blank lines are skipped.
pub fn read_rows(path: &Path, r: &mut RunResult) -> std::io::Result<()> {
    let bad = |line: u64, what: String| {
        std::io::Error::new(std::io::ErrorKind::InvalidData, format!("{}:{line}: {what}", path.display()))
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_reader(std::fs::File::open(path)?);
    let mut record = csv::StringRecord::new();
    let n = match next_record(&mut reader, &mut record, &bad)? {
        Some(_) => record.len().saturating_sub(1),
        None => 0,
    };
    if n != r.columns.len() {
        return Err(bad(1, format!("{n} columns; the run recorded {}", r.columns.len())));
    }
    r.times.clear();
    r.rows.clear();
    while let Some(line) = next_record(&mut reader, &mut record, &bad)? {
        let last = record.len() - 1;
        // A CRLF line's last cell ends in the CR.
        let mut cells =
            record.iter().enumerate().map(|(k, c)| if k == last { c.strip_suffix('\r').unwrap_or(c) } else { c });
        let t = cells.next().and_then(|c| c.parse::<f64>().ok()).ok_or_else(|| bad(line, "no time".into()))?;
        let row: Vec<f64> = cells.map(|c| c.parse::<f64>().unwrap_or(f64::NAN)).collect();
        if row.len() != n {
            return Err(bad(line, format!("{} values, {n} expected", row.len())));
        }
        r.times.push(t);
        r.rows.push(row);
    }
    Ok(())
}

/// Reads the next record of `reader` into `record`; returns its line (1:
/// the header), None at the end.
fn next_record(
    reader: &mut csv::Reader<std::fs::File>,
    record: &mut csv::StringRecord,
    bad: &dyn Fn(u64, String) -> std::io::Error,
) -> std::io::Result<Option<u64>> {
    let start = reader.position().line();
    match reader.read_record(record) {
        Ok(false) => Ok(None),
        // csv's position of a record is where it began to read it, before
        // the blank lines it skips: the record is on the line before the
        // one the reader is at now, or on that one at the end of a file
        // without a final newline.
        Ok(true) => Ok(Some(start.max(reader.position().line().saturating_sub(1)))),
        Err(e) => {
            let (line, text) = (e.position().map_or(start, csv::Position::line), e.to_string());
            Err(match e.into_kind() {
                csv::ErrorKind::Io(e) => e,
                _ => bad(line, text),
            })
        }
    }
}

/// `results.csv` of a run kept in memory (the in-process reference), in the
/// format of [`CsvStream`]; `r.columns` are the column headers.
pub fn write_csv(path: &Path, r: &RunResult) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::with_capacity(1 << 16, std::fs::File::create(path)?);
    w.write_all(&header_text(&r.columns)?)?;
    let mut row = Vec::new();
    for (t, values) in r.times.iter().zip(&r.rows) {
        row.clear();
        row.push(*t);
        row.extend_from_slice(values);
        write_row(&mut w, &row)?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    /// A file that takes `room` bytes, then reports a full disk.
    struct Disk {
        bytes: Arc<Mutex<Vec<u8>>>,
        room: usize,
    }

    impl Write for Disk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            let mut bytes = self.bytes.lock().unwrap();
            if bytes.len() + buf.len() > self.room {
                return Err(std::io::Error::new(std::io::ErrorKind::StorageFull, "no space left on device"));
            }
            bytes.extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn stream(room: usize) -> (CsvStream, Arc<Mutex<Vec<u8>>>) {
        let bytes = Arc::new(Mutex::new(Vec::new()));
        let disk = Disk { bytes: bytes.clone(), room };
        let s =
            CsvStream::to_writer(Path::new("out/results.csv"), Box::new(disk), &["a".into(), "b, c".into()]).unwrap();
        (s, bytes)
    }

    /// Rows with numbers of every size, and the file as std's `{}` and
    /// `{:e}` write them (whichever is shorter where `{}` has a run of zeros).
    fn rows(n: usize) -> (Vec<[f64; 3]>, String) {
        let std_text = |v: f64| {
            let (a, b) = (format!("{v}"), format!("{v:e}"));
            if a.contains("00") && b.len() < a.len() {
                b
            } else {
                a
            }
        };
        let mut text = "time,a,\"b, c\"\n".to_string();
        let rows: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let x = i as f64;
                [x * 1e-4, (x * 0.37).sin() * 10f64.powi(i as i32 % 40 - 20), -1.0 / (1.0 + x)]
            })
            .collect();
        for r in &rows {
            text.push_str(&r.iter().map(|&v| std_text(v)).collect::<Vec<_>>().join(","));
            text.push('\n');
        }
        (rows, text)
    }

    #[test]
    fn the_stream_writes_every_row_in_order_across_blocks() {
        for n in [0, 1, 2, BLOCK_ROWS, BLOCK_ROWS + 1, BLOCK_ROWS + 2, 5 * BLOCK_ROWS + 17] {
            let (s, bytes) = stream(usize::MAX);
            let mut s = s;
            let (rows, expected) = rows(n);
            for r in &rows {
                s.row(r[0], &r[1..]).unwrap();
            }
            s.finish().unwrap();
            assert_eq!(String::from_utf8(bytes.lock().unwrap().clone()).unwrap(), expected, "{n} rows");
        }
    }

    #[test]
    fn the_first_row_is_on_disk_before_the_second_comes() {
        let (mut s, bytes) = stream(usize::MAX);
        s.row(0.0, &[1.5, 2.0]).unwrap();
        assert_eq!(String::from_utf8(bytes.lock().unwrap().clone()).unwrap(), "time,a,\"b, c\"\n0,1.5,2\n");
        s.finish().unwrap();
    }

    #[test]
    fn a_stream_dropped_unfinished_writes_its_rows() {
        let (mut s, bytes) = stream(usize::MAX);
        let (rows, expected) = rows(3 * BLOCK_ROWS + 5);
        for r in &rows {
            s.row(r[0], &r[1..]).unwrap();
        }
        drop(s);
        assert_eq!(String::from_utf8(bytes.lock().unwrap().clone()).unwrap(), expected);
    }

    /// A full disk under the writer thread: the error reaches the run, with
    /// the file's name, by a later row or by finish; the rows before it are
    /// on disk.
    #[test]
    fn a_full_disk_is_reported_with_the_file_name() {
        let (rows, expected) = rows(10 * BLOCK_ROWS);
        for room in [expected.len() / 2, 200] {
            let (mut s, bytes) = stream(room);
            let error = rows.iter().find_map(|r| s.row(r[0], &r[1..]).err()).or_else(|| s.finish().err());
            let error = error.expect("the full disk is reported");
            assert_eq!(error.kind(), std::io::ErrorKind::StorageFull);
            assert!(error.to_string().starts_with("writing out/results.csv: no space left"), "{error}");
            let written = String::from_utf8(bytes.lock().unwrap().clone()).unwrap();
            assert!(expected.starts_with(&written) && written.len() <= room, "{} bytes of {room}", written.len());
        }
    }

    /// The disk fills while the header and first row are written.
    #[test]
    fn a_full_disk_at_the_first_row_is_reported_there() {
        let (mut s, _) = stream(10);
        let error = s.row(0.0, &[1.0, 2.0]).unwrap_err();
        assert!(error.to_string().starts_with("writing out/results.csv: no space left"), "{error}");
    }

    /// read_rows as it was before csv read the file: lines split at commas.
    fn split_at_commas(path: &Path, r: &mut RunResult) -> std::io::Result<()> {
        use std::io::BufRead;
        let bad = |line: usize, what: String| {
            std::io::Error::new(std::io::ErrorKind::InvalidData, format!("{}:{line}: {what}", path.display()))
        };
        let mut lines = std::io::BufReader::new(std::fs::File::open(path)?).lines();
        let header = lines.next().transpose()?.unwrap_or_default();
        let n = header.split(',').count().saturating_sub(1);
        if n != r.columns.len() {
            return Err(bad(1, format!("{n} columns; the run recorded {}", r.columns.len())));
        }
        r.times.clear();
        r.rows.clear();
        for (i, line) in lines.enumerate() {
            let line = line?;
            let mut cells = line.split(',').map(|c| c.parse::<f64>());
            let t = cells.next().and_then(Result::ok).ok_or_else(|| bad(i + 2, "no time".into()))?;
            let row: Vec<f64> = cells.map(|c| c.unwrap_or(f64::NAN)).collect();
            if row.len() != n {
                return Err(bad(i + 2, format!("{} values, {n} expected", row.len())));
            }
            r.times.push(t);
            r.rows.push(row);
        }
        Ok(())
    }

    /// The times' and rows' bits as read, or the error's words.
    type Read = Result<(Vec<u64>, Vec<Vec<u64>>), String>;

    /// `text` read by [`read_rows`] and by [`split_at_commas`].
    fn read_both(text: &str, columns: usize) -> [Read; 2] {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("results.csv");
        std::fs::write(&path, text).expect("written");
        let run = || RunResult { columns: (0..columns).map(|k| format!("c{k}")).collect(), ..RunResult::default() };
        let bits = |r: RunResult| {
            let rows = r.rows.iter().map(|row| row.iter().map(|v| v.to_bits()).collect()).collect();
            (r.times.iter().map(|t| t.to_bits()).collect(), rows)
        };
        let (mut a, mut b) = (run(), run());
        let csv = read_rows(&path, &mut a).map(|()| bits(a)).map_err(|e| e.to_string());
        let split = split_at_commas(&path, &mut b).map(|()| bits(b)).map_err(|e| e.to_string());
        [csv, split]
    }

    /// The same rows, bit for bit, and the same errors with the same lines,
    /// as the lines split at commas gave.
    #[test]
    fn read_rows_reads_what_splitting_at_commas_read() {
        // Rows of numbers of every size (with a header the commas split
        // alike: `"b, c"` they split in two).
        let (_, many) = rows(3 * BLOCK_ROWS);
        let many = many.replacen("\"b, c\"", "b", 1);
        for (text, columns) in [
            (many.as_str(), 2),
            ("time,a,b\n0,1.5,-2e-300\n0.1,NaN,inf\n0.2,,x\n", 2),
            ("time,a\r\n0,1\r\n1e-3,5e-324\r\n", 1),
            ("time,a\n0,1\n0.5,2", 1),
            ("time,a\n", 1),
            ("time\n0\n1\n", 0),
            ("", 0),
            ("", 1),
            ("time,a,b\n0,1,2\n", 1),
            ("time,a\n0,1\n0.5,2,3\n", 1),
            ("time,a\n0,1\n0.5\n", 1),
            ("time,a\n0,1\nnow,2\n", 1),
            ("time,a\n0,1\n  \n", 1),
            ("time,a\n0,1\n,2\n", 1),
        ] {
            let [csv, split] = read_both(text, columns);
            assert!(csv.as_ref().is_ok_and(|r| !r.0.is_empty()) || text.len() < 100, "{:?}", csv.map(|r| r.0.len()));
            assert_eq!(csv, split, "{:?}", &text[..text.len().min(100)]);
        }
        let [csv, _] = read_both("time,a\n0,1\nnow,2\n", 1);
        assert!(csv.unwrap_err().ends_with("results.csv:3: no time"));
    }

    /// Where csv reads the file as CSV and the commas did not: a quoted
    /// header with a comma (an array variable's name) is one column, and a
    /// blank line is skipped; the lines named after it are still right.
    #[test]
    fn read_rows_reads_quoted_headers_and_skips_blank_lines() {
        let (_, many) = rows(3);
        let [csv, split] = read_both(&many, 2);
        assert_eq!(csv.map(|r| r.0.len()), Ok(3));
        assert!(split.unwrap_err().ends_with("results.csv:1: 3 columns; the run recorded 2"));
        let [csv, _] = read_both("time,\"a[1,2]\"\n0,1\n0.5,2\n", 1);
        assert_eq!(csv, Ok((vec![0f64.to_bits(), 0.5f64.to_bits()], vec![vec![1f64.to_bits()], vec![2f64.to_bits()]])));
        let [csv, _] = read_both("time,a\n0,1\n\n\n0.5,2\n", 1);
        assert_eq!(csv.map(|r| r.0.len()), Ok(2));
        let [csv, _] = read_both("time,a\n0,1\n\n\n0.5,2,3\n1,2\n", 1);
        assert!(csv.unwrap_err().ends_with("results.csv:5: 2 values, 1 expected"));
    }
}
