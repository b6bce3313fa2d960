// Drive one robot of `lvca live` from a browser with roslibjs 2.x, through the rosbridge
// subset the same port speaks (docs/live-protocol.md, "rosbridge v2 subset"; this page is
// explained in docs/roslibjs.md). roslibjs 2.x is an ES module with bare imports
// ("eventemitter3", "uuid", ...), which a browser cannot resolve: `npm run build` bundles it
// with this file into dist/main.js, which index.html loads.
//
// Units: lengths m, angles rad (shown in degrees), speeds m/s and rad/s, forces N, times s.
import { Ros, Topic } from "roslib";

/** Commands a second while connected: the server's dead-man (0.5 s by default) stops a robot
 * that hears nothing, so a teleoperation client keeps publishing, zeros included. */
const RATE_HZ = 20;

const $ = (id) => document.getElementById(id);
const page = {
  ros: null,
  robot: null,
  cmdVel: null,
  done: null,
  timer: null,
  held: new Set(), // the directions held down: "forward", "back", "left", "right"
  sent: 0,         // cmd_vel messages published
  connected: false, // the WebSocket opened once
  finished: false,  // done was said: no more commands
};
window.example = page; // for the browser console (and the test, which reads only the page's text)

function say(text) {
  $("status").textContent = text;
}

function log(text) {
  const line = document.createElement("li");
  line.textContent = text;
  $("log").append(line);
}

/** The rosbridge URL of the address `lvca live` printed (http://HOST:PORT/?token=T): the same
 * host, port and token, on ws: (wss: for https:). */
function rosbridgeUrl(address) {
  const url = new URL(address);
  if (url.protocol !== "http:" && url.protocol !== "https:") {
    throw new Error(`${address}: give the http:// address lvca live printed`);
  }
  const token = url.searchParams.get("token");
  const ws = `${url.protocol === "https:" ? "wss" : "ws"}://${url.host}/`;
  return token === null ? ws : `${ws}?token=${encodeURIComponent(token)}`;
}

/** The yaw (rad) of a quaternion about z. */
function yaw(q) {
  return Math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z));
}

/** The command of the keys and buttons held: v_ref (m/s) and omega_ref (rad/s). */
function command() {
  const speed = Number($("speed").value);
  const turn = Number($("turn").value);
  const h = page.held;
  return {
    v: speed * ((h.has("forward") ? 1 : 0) - (h.has("back") ? 1 : 0)),
    omega: turn * ((h.has("left") ? 1 : 0) - (h.has("right") ? 1 : 0)),
  };
}

function publishCommand() {
  if (page.finished || page.cmdVel === null) return;
  const { v, omega } = command();
  page.cmdVel.publish({ linear: { x: v, y: 0, z: 0 }, angular: { x: 0, y: 0, z: omega } });
  page.sent += 1;
  $("sent").textContent = `${page.sent} sent, the last v_ref = ${v.toFixed(2)} m/s, omega_ref = ${omega.toFixed(2)} rad/s`;
}

function showOdom(m) {
  const p = m.pose.pose.position;
  const theta = yaw(m.pose.pose.orientation);
  const stamp = m.header.stamp;
  const t = (stamp.secs ?? stamp.sec) + (stamp.nsecs ?? stamp.nanosec) * 1e-9;
  $("pose").textContent = `x = ${p.x.toFixed(2)} m, y = ${p.y.toFixed(2)} m, theta = ${(theta * 180 / Math.PI).toFixed(1)} deg`;
  $("twist").textContent = `v = ${m.twist.twist.linear.x.toFixed(2)} m/s, omega = ${m.twist.twist.angular.z.toFixed(2)} rad/s`;
  $("time").textContent = `t = ${t.toFixed(2)} s (step ${m.header.seq})`;
}

function connect(address, robot) {
  const url = rosbridgeUrl(address);
  page.robot = robot;
  say(`connecting to ${url.replace(/token=[^&]*/, "token=…")}`);
  const ros = new Ros({ url });
  page.ros = ros;

  ros.on("connection", () => {
    page.connected = true;
    say(`connected; driving ${robot}`);
    // the refusals of the server as status messages (by default it sends none, as rosbridge)
    ros.setStatusLevel("error");
    ros.on("status", (m) => log(`${m.level}: ${m.msg}`));

    // rosapi: the first thing a ROS tool asks
    ros.getTopics(
      (result) => {
        const list = $("topics");
        list.replaceChildren(...result.topics.map((name, i) => {
          const item = document.createElement("li");
          item.textContent = `${name} (${result.types[i]})`;
          return item;
        }));
      },
      (error) => log(`get_topics failed: ${error}`),
    );

    new Topic({ ros, name: `/${robot}/odom`, messageType: "nav_msgs/Odometry" }).subscribe(showOdom);
    new Topic({ ros, name: `/${robot}/haptic_force`, messageType: "std_msgs/Float64" }).subscribe((m) => {
      $("force").textContent = `f = ${m.data.toFixed(2)} N`;
    });

    // advertising cmd_vel takes the robot; the run starts once every live robot is taken
    page.cmdVel = new Topic({ ros, name: `/${robot}/cmd_vel`, messageType: "geometry_msgs/Twist" });
    page.cmdVel.advertise();
    page.done = new Topic({ ros, name: `/${robot}/done`, messageType: "std_msgs/Empty" });
    page.timer = setInterval(publishCommand, 1000 / RATE_HZ);
    $("done").disabled = false;
  });
  ros.on("close", () => {
    clearInterval(page.timer);
    page.cmdVel = null;
    $("done").disabled = true;
    if (!page.connected) {
      // a browser tells a page nothing of why: a 403 (the Origin, the token) looks like no server
      say(`could not connect: is lvca live running, with --allow-origin ${window.location.origin}, and is the token right?`);
    } else {
      say(page.finished ? "closed: the run has ended" : "closed: the run ended, or the server stopped");
    }
  });
}

function sayDone() {
  if (page.done === null || page.finished) return;
  publishCommand(); // the keys held until now, then no more
  page.finished = true;
  clearInterval(page.timer);
  page.done.publish({});
  say(`done sent for ${page.robot}: the run ends when the operators of every live robot are done`);
}

// -- the controls: keys (arrows or WASD) and buttons, held down to drive -----------------------

const KEYS = {
  ArrowUp: "forward", w: "forward", ArrowDown: "back", s: "back",
  ArrowLeft: "left", a: "left", ArrowRight: "right", d: "right",
};

document.addEventListener("keydown", (e) => {
  if (e.target instanceof HTMLInputElement) return; // typing an address or a speed
  const direction = KEYS[e.key];
  if (direction !== undefined) {
    page.held.add(direction);
    e.preventDefault();
  } else if (e.key === " ") {
    page.held.clear();
    e.preventDefault();
  }
});
document.addEventListener("keyup", (e) => {
  const direction = KEYS[e.key];
  if (direction !== undefined) page.held.delete(direction);
});
window.addEventListener("blur", () => page.held.clear()); // a key released in another window

for (const direction of ["forward", "back", "left", "right"]) {
  const button = $(direction);
  button.addEventListener("pointerdown", () => page.held.add(direction));
  for (const end of ["pointerup", "pointerleave", "pointercancel"]) {
    button.addEventListener(end, () => page.held.delete(direction));
  }
}
$("stop").addEventListener("click", () => page.held.clear());
$("done").addEventListener("click", sayDone);

$("connect").addEventListener("submit", (e) => {
  e.preventDefault();
  if (page.ros !== null) return;
  try {
    connect($("address").value.trim(), $("robot").value.trim());
    $("go").disabled = true;
  } catch (error) {
    say(String(error.message ?? error));
  }
});

// ?address=<the URL lvca live printed, URL-encoded>&robot=NAME fill the form
const query = new URLSearchParams(window.location.search);
if (query.has("address")) $("address").value = query.get("address");
if (query.has("robot")) $("robot").value = query.get("robot");
