// A small stand-in for the job-compiler API that Flamenco Manager documents
// (author.Task/Command, task.addCommand/addDependency, job.addTask, frameChunker,
// path, print, formatTimestampLocal). It is NOT Flamenco: it lets the tests run a
// job type's compileJob() in Node and look at the tasks it authors.
//
//   node flamenco_standin.js JOB_SCRIPT.js SETTINGS.json  ->  JSON of the tasks on stdout

const fs = require("fs");
const nodePath = require("path");
const vm = require("vm");

function frameChunker(frames, chunkSize) {
    // Flamenco's chunker: expand "1-10, 15" to frames, cut into chunks, write each as "a-b" or "a".
    const all = [];
    for (const part of `${frames}`.split(",")) {
        const [a, b] = part.trim().split("-").map((v) => parseInt(v, 10));
        for (let f = a; f <= (isNaN(b) ? a : b); f++) all.push(f);
    }
    const chunks = [];
    for (let i = 0; i < all.length; i += chunkSize) {
        const chunk = all.slice(i, i + chunkSize);
        chunks.push(chunk.length > 1 ? `${chunk[0]}-${chunk[chunk.length - 1]}` : `${chunk[0]}`);
    }
    return chunks;
}

class Task {
    constructor(name, type) { this.name = name; this.type = type; this.commands = []; this.dependencies = []; }
    addCommand(command) { this.commands.push(command); }
    addDependency(task) { this.dependencies.push(task.name); }
}

const [scriptPath, settingsPath] = process.argv.slice(2);
const tasks = [];
const context = {
    author: {
        Task: (name, type) => new Task(name, type),
        Command: (name, parameters) => ({ name, parameters }),
    },
    path: {
        join: (...parts) => nodePath.posix.join(...parts),
        dirname: (p) => nodePath.posix.dirname(p),
        basename: (p) => nodePath.posix.basename(p),
        stem: (p) => nodePath.posix.basename(p, nodePath.posix.extname(p)),
    },
    frameChunker,
    formatTimestampLocal: () => "2026-12-13_000000",
    print: () => {},
};
vm.createContext(context);
vm.runInContext(fs.readFileSync(scriptPath, "utf8") + "\nthis.JOB_TYPE = JOB_TYPE; this.compileJob = compileJob;",
                context);
const job = { settings: JSON.parse(fs.readFileSync(settingsPath, "utf8")), created: new Date(0),
              addTask: (task) => tasks.push(task) };
try {
    context.compileJob(job);
    console.log(JSON.stringify({ label: context.JOB_TYPE.label, settings: job.settings, tasks }));
} catch (error) {
    console.log(JSON.stringify({ error: `${error}` }));
}
